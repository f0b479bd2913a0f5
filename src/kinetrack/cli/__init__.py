"""The ``kinetrack`` command line: a module per command group; each command parses its
flags, calls one library verb and prints.

Bad input anywhere gives one line ``error: ...`` on stderr and exit status 2, no traceback.
"""

from __future__ import annotations

import os
import sys

import click

from kinetrack.cli.design import (
    animate_command,
    design_command,
    diagnose_command,
    surrogate_command,
)
from kinetrack.cli.report import analyze_command, reproduce_command
from kinetrack.cli.run import run_command, tracks_command
from kinetrack.cli.study import study_group


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(package_name="kinetrack")
def cli() -> None:
    """kinetrack: encounter-based information propagation in multi-robot tracking."""


for command in (
    run_command,
    study_group,
    analyze_command,
    reproduce_command,
    diagnose_command,
    design_command,
    tracks_command,
    animate_command,
    surrogate_command,
):
    cli.add_command(command)


def _full_short_help(group: click.Group) -> None:
    """Command lists show each command's whole first line (click cuts at 45 characters)."""
    for command in group.commands.values():
        if command.help and not command.short_help:
            text = command.help.strip().splitlines()[0].rstrip(".")
            command.short_help = text
            # click cuts even a given short help to the terminal; wrapping it is enough
            command.get_short_help_str = lambda limit=45, text=text: text
        if isinstance(command, click.Group):
            _full_short_help(command)


_full_short_help(cli)


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: click's usage errors also become one line, exit 2."""
    from kinetrack.engine.simulate import EngineError
    from kinetrack.studies.runner import StudyStopped

    args = sys.argv[1:] if argv is None else argv
    if not args:
        click.echo(cli.get_help(click.Context(cli, info_name="kinetrack")))
        sys.exit(0)
    try:
        code = cli.main(args=args, prog_name="kinetrack", standalone_mode=False)
    except click.BadParameter as exc:
        name = exc.param.opts[-1] if exc.param is not None and exc.param.opts else "value"
        if exc.param is not None and exc.param.param_type_name == "argument":
            name = exc.param.human_readable_name
        message = f"{name} {exc.message}".replace("\n", " ")
        click.echo(f"error: {message} (see 'kinetrack {_command_of(exc)}--help')", err=True)
        sys.exit(2)
    except click.UsageError as exc:
        message = exc.format_message().replace("\n", " ")
        click.echo(f"error: {message} (see 'kinetrack {_command_of(exc)}--help')", err=True)
        sys.exit(2)
    except click.ClickException as exc:
        click.echo(f"error: {exc.format_message()}", err=True)
        sys.exit(exc.exit_code)
    except (click.Abort, KeyboardInterrupt) as exc:
        stop = exc if isinstance(exc, StudyStopped) else exc.__cause__  # click wraps it
        if isinstance(stop, StudyStopped):
            click.echo(stop.describe(), err=True)
            sys.exit(128 + stop.signum)
        click.echo("interrupted", err=True)
        sys.exit(130)
    except BrokenPipeError:
        # The reader (`| head`) is gone: stop quietly, as command-line tools do.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        sys.exit(141)
    except EngineError as exc:
        click.echo(f"error: {exc} (a kinetrack bug: please report it)", err=True)
        sys.exit(1)
    sys.exit(code if isinstance(code, int) else 0)


def _command_of(exc: click.UsageError) -> str:
    ctx = exc.ctx
    if ctx is None or ctx.parent is None:
        return ""
    return ctx.command_path.split(" ", 1)[1] + " " if " " in ctx.command_path else ""


__all__ = ["cli", "main"]
