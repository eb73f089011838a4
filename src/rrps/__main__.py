from rrps.cli import entry

entry()
