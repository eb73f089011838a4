"""Write docs/cli.md, the command reference, from the command line's own --help texts.

    python docs/gen_cli.py

tests/test_docs.py fails when docs/cli.md differs from what this writes, so the reference
cannot fall behind the commands.
"""

from pathlib import Path

import click

from rrps.cli import main

WIDTH = 88  # the help texts wrapped at a fixed width, whatever the terminal


def _help(cmd: click.Command, name: str, parent: click.Context | None = None) -> str:
    ctx = click.Context(
        cmd, info_name=name, parent=parent, max_content_width=WIDTH, terminal_width=WIDTH
    )
    return cmd.get_help(ctx)


def reference() -> str:
    """The page: ``rrps --help``, then each command's ``--help``, in the group's order."""
    root = click.Context(main, info_name="rrps", max_content_width=WIDTH, terminal_width=WIDTH)
    parts = [
        "# Command reference\n\nEvery command's `--help`, as the command line prints it "
        "(this page is written by `python docs/gen_cli.py` and checked by the tests).\n",
        f"## rrps\n\n```text\n{_help(main, 'rrps')}\n```\n",
    ]
    for name in main.list_commands(root):
        cmd = main.get_command(root, name)
        parts.append(f"## rrps {name}\n\n```text\n{_help(cmd, name, root)}\n```\n")
    return "\n".join(parts)


if __name__ == "__main__":
    out = Path(__file__).with_name("cli.md")
    out.write_text(reference())
    print(out)
