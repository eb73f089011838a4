from rrps.cli import entry

if __name__ == "__main__":  # a guard: spawned workers import this module too
    entry()
