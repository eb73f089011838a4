"""The ``rrps`` command line.

Units at the CLI: angles in degrees, lengths in metres (Config III's z), rates in rad/s.
The Python API works in radians and metres. Every error in the user's input is one line on
stderr, ``rrps: error: ...``, with exit code 2 and no output file left behind.
"""

from __future__ import annotations

import sys

import click

from rrps.cli import dynamics, geometry, planning, studies  # noqa: F401  (they register the commands)
from rrps.cli.app import CLI_UNITS, main
from rrps.errors import CheckFailed, InputError, one_line

__all__ = ["CLI_UNITS", "entry", "main", "run"]


def _dispatch(argv: list[str] | None) -> int:
    """Run one command; its exit code (0, 1, 2 or 3) by the module docstring's rules."""
    args = sys.argv[1:] if argv is None else list(argv)
    if not args:
        with click.Context(main, info_name="rrps") as ctx:
            click.echo(main.get_help(ctx))
        return 0
    try:
        main.main(args=args, prog_name="rrps", standalone_mode=False)
    except InputError as exc:
        click.echo(f"rrps: error: {exc}", err=True)
        return 2
    except CheckFailed as exc:
        click.echo(f"rrps: check failed: {exc}", err=True)
        return 3
    except click.exceptions.Abort:
        click.echo("rrps: aborted", err=True)
        return 1
    except click.ClickException as exc:
        click.echo(f"rrps: error: {one_line(exc.format_message())}", err=True)
        return 2
    except click.exceptions.Exit as exc:
        return exc.exit_code
    return 0


def run(argv: list[str] | None = None) -> int:
    """Run one rrps command line.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``rrps`` (default: sys.argv[1:]).

    Returns
    -------
    int
        The exit code: 0 success, 2 bad input (one line on stderr), 3 a computation that
        ran and failed its check.

    Notes
    -----
    The files of a run are renamed into place only when it exits 0: a run that fails
    leaves the file system as it was (:func:`rrps.atomic.transaction`). JAX is imported,
    and configured (:func:`rrps.runtime.configure`), when a command first needs a JAX
    kernel (:mod:`rrps.core.lazy`): a 3-(rR)PS pose, answered by the compiled kernel, or
    ``--help``, never imports it.
    """
    from rrps.atomic import transaction

    with transaction(commit=False) as tx:
        code = _dispatch(argv)
        tx.commit() if code == 0 else tx.rollback()
    return code


def entry() -> None:
    """The ``rrps`` console script: :func:`run` on sys.argv, then exit with its code.

    Returns
    -------
    None
        It exits the process.
    """
    sys.exit(run())
