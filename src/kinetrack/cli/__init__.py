"""The ``kinetrack`` command line: a module per command group; each command parses its
flags, calls one library verb and prints.

Bad input anywhere gives one line ``error: ...`` on stderr and exit status 2, no traceback.
"""

from __future__ import annotations

import gc
import importlib
import os
import sys
from typing import Any

import click

from kinetrack._version import __version__

COMMANDS: dict[str, str] = {
    "run": "kinetrack.cli.run:run_command",
    "study": "kinetrack.cli.study:study_group",
    "analyze": "kinetrack.cli.report:analyze_command",
    "reproduce": "kinetrack.cli.report:reproduce_command",
    "diagnose": "kinetrack.cli.design:diagnose_command",
    "design": "kinetrack.cli.design:design_command",
    "tracks": "kinetrack.cli.run:tracks_command",
    "animate": "kinetrack.cli.design:animate_command",
    "surrogate": "kinetrack.cli.design:surrogate_command",
}
"""Each command's name and where it lives: a command's module loads only when it is
used (or listed by ``--help``), so ``kinetrack --version`` imports no engine."""


CLOSED_PIPE = 141
"""Exit status when the reader of our output goes away (``| head``): 128 + SIGPIPE, as
``yes | head`` gives, with nothing printed."""


class LazyGroup(click.Group):
    """A group whose commands are imported on first use (the click docs' lazy group)."""

    def __init__(self, *args: Any, lazy_commands: dict[str, str], **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.lazy_commands = lazy_commands
        self._loaded: dict[str, click.Command] = {}

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted({*super().list_commands(ctx), *self.lazy_commands})

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in self.lazy_commands:
            return super().get_command(ctx, cmd_name)
        if cmd_name not in self._loaded:
            module_name, attribute = self.lazy_commands[cmd_name].split(":")
            command = getattr(importlib.import_module(module_name), attribute)
            _full_short_help(command)
            self._loaded[cmd_name] = command
        return self._loaded[cmd_name]


@click.group(
    cls=LazyGroup,
    lazy_commands=COMMANDS,
    context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100},
)
@click.version_option(version=__version__, prog_name="kinetrack")
def cli() -> None:
    """kinetrack: encounter-based information propagation in multi-robot tracking."""


def _full_short_help(command: click.Command) -> None:
    """Command lists show each command's whole first line (click cuts at 45 characters)."""
    if command.help and not command.short_help:
        text = command.help.strip().splitlines()[0].rstrip(".")
        command.short_help = text
        # click cuts even a given short help to the terminal; wrapping it is enough
        command.get_short_help_str = lambda limit=45, text=text: text
    if isinstance(command, click.Group):
        for sub in command.commands.values():
            _full_short_help(sub)


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: click's usage errors also become one line, exit 2."""
    args = sys.argv[1:] if argv is None else argv
    if not args:
        click.echo(cli.get_help(click.Context(cli, info_name="kinetrack")))
        sys.exit(0)
    try:
        code = cli.main(args=args, prog_name="kinetrack", standalone_mode=False)
    except SystemExit as exc:
        if type(sys.stdout).__name__.endswith("PacifyFlushWrapper"):  # click 8.1 and 8.2+
            sys.exit(CLOSED_PIPE)  # click caught the closed pipe and chose status 1
        raise exc from None
    except click.MissingParameter as exc:
        name = "an argument" if exc.param is None else exc.param.human_readable_name
        if exc.param is not None and exc.param.param_type_name == "option":
            name = exc.param.opts[-1]  # the flag (--out), not its destination (out)
        where = _command_of(exc, args)
        click.echo(f"error: missing {name} (see 'kinetrack {where}--help')", err=True)
        sys.exit(2)
    except click.BadParameter as exc:
        name = exc.param.opts[-1] if exc.param is not None and exc.param.opts else "value"
        if exc.param is not None and exc.param.param_type_name == "argument":
            name = exc.param.human_readable_name
        message = f"{name} {exc.message}".replace("\n", " ")
        click.echo(f"error: {message} (see 'kinetrack {_command_of(exc, args)}--help')", err=True)
        sys.exit(2)
    except click.UsageError as exc:
        message = exc.format_message().replace("\n", " ")
        click.echo(f"error: {message} (see 'kinetrack {_command_of(exc, args)}--help')", err=True)
        sys.exit(2)
    except click.ClickException as exc:
        click.echo(f"error: {exc.format_message()}", err=True)
        sys.exit(exc.exit_code)
    except (click.Abort, KeyboardInterrupt) as exc:
        from kinetrack.errors import StudyStopped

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
        sys.exit(CLOSED_PIPE)
    except MemoryError:
        # the checks before the work estimate its memory; this catches what they missed
        click.echo(
            "error: out of memory: this command asked for more than the machine has; make "
            "it smaller (fewer robots, a shorter run, a larger step); anything already "
            "written is kept",
            err=True,
        )
        sys.exit(2)
    except RuntimeError as exc:
        from kinetrack.errors import EngineError

        if not isinstance(exc, EngineError):
            raise
        click.echo(f"error: {exc} (a kinetrack bug: please report it)", err=True)
        sys.exit(1)
    if argv is None:
        # The console script ends now: its last collection need not walk a heap that the
        # report's analyses filled (a fifth of a second of teardown).
        gc.freeze()
    sys.exit(code if isinstance(code, int) else 0)


def _command_of(exc: click.UsageError, args: list[str]) -> str:
    """The command words of the refused line (``study run ``), for its ``--help``."""
    ctx = exc.ctx
    if ctx is not None and ctx.parent is not None:
        return ctx.command_path.split(" ", 1)[1] + " " if " " in ctx.command_path else ""
    words, group = [], cli  # a refusal of the command line as a whole carries no context
    for word in args:
        if not isinstance(group, click.Group) or word not in group.list_commands(None):
            break
        words.append(word)
        group = group.get_command(None, word)
    return "".join(f"{word} " for word in words)


__all__ = ["cli", "main"]
