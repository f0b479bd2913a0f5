"""What every command shares: parameter types that refuse non-finite numbers and
out-of-range seeds, the common options, the scenario flags, and the one error form.

Bad input anywhere gives one line ``error: ...`` on stderr and exit status 2, no
traceback. Library errors name arguments (``directory 'x' ...``); :func:`friendly_errors`
says which flag that was (``--out 'x' ...``).
"""

from __future__ import annotations

import functools
import math
import re
import sys
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from kinetrack.config import (
    FLAG_FIELDS,
    SEED_LIMIT,
    ConfigError,
    Scenario,
    load_scenario,
    make_scenario,
)


class FiniteFloat(click.ParamType):
    """A float flag that refuses ``inf`` and ``nan`` (click's FLOAT takes both)."""

    name = "FLOAT"

    def convert(self, value: Any, param, ctx) -> float:
        try:
            number = float(value)
        except (TypeError, ValueError):
            self.fail(f"must be a number (got {value!r})", param, ctx)
        if not math.isfinite(number):
            self.fail(f"must be a finite number (got {value!r})", param, ctx)
        return number


class SeedType(click.ParamType):
    """A seed: a whole number in ``[0, 2**63)``."""

    name = "SEED"

    def convert(self, value: Any, param, ctx) -> int:
        try:
            seed = int(str(value), 10)
        except ValueError:
            self.fail(f"must be a whole number in [0, 2**63) (got {value!r})", param, ctx)
        if not 0 <= seed < SEED_LIMIT:
            self.fail(f"must be >= 0 and < 2**63 (got {seed})", param, ctx)
        return seed


class CountType(click.ParamType):
    """A whole number >= ``minimum`` (replicates, workers, frames)."""

    name = "INTEGER"

    def __init__(self, minimum: int = 1) -> None:
        self.minimum = minimum

    def convert(self, value: Any, param, ctx) -> int:
        try:
            count = int(str(value), 10)
        except ValueError:
            self.fail(f"must be a whole number >= {self.minimum} (got {value!r})", param, ctx)
        if count < self.minimum:
            self.fail(f"must be >= {self.minimum} (got {count})", param, ctx)
        return count


FINITE = FiniteFloat()
COUNT = CountType(1)
READING_GUIDE = (
    "see 'Reading the output' in the docs (docs/reading-output.md): what each number "
    "means and what to change"
)
"""The line ``run`` and ``diagnose`` end with."""

seed_option = click.option(
    "--seed", type=SeedType(), default=2026, show_default=True, help="study seed, in [0, 2**63)"
)
json_option = click.option("--json", "as_json", is_flag=True, help="print one JSON object")
quiet_option = click.option("--quiet", is_flag=True, help="no progress output")
replicates_option = click.option(
    "--replicates", type=COUNT, default=10, show_default=True, help="independent runs"
)
override_replicates_option = click.option(
    "--replicates", type=COUNT, default=None, help="override the study's replicate count"
)
processes_option = click.option(
    "--workers", type=COUNT, default=None, help="worker processes (default: all cores)"
)
executor_options = (
    click.option(
        "--executor", type=click.Choice(["local", "dask"]), default="local", show_default=True
    ),
    click.option("--scheduler", default=None, help="Dask scheduler address tcp://HOST:PORT"),
)
analysis_options = (
    click.option(
        "--band-quantiles",
        nargs=2,
        type=FINITE,
        default=(0.25, 0.75),
        show_default=True,
        help="completion fractions bounding the access band, 0 < low < high < 1",
    ),
    click.option(
        "--raw-coverage",
        is_flag=True,
        help="enter Lambda raw, not as log10 Lambda, in the predictive models",
    ),
    click.option(
        "--connected-threshold",
        type=FINITE,
        default=0.60,
        show_default=True,
        help="Lambda above which runs form the connected subset (Table 3)",
    ),
)


def analysis_settings(band_quantiles, raw_coverage: bool, connected_threshold: float):
    """AnalysisOptions from the analysis flags (validated here, before any work)."""
    from kinetrack.analysis.options import AnalysisOptions

    return AnalysisOptions(
        band_quantiles=tuple(band_quantiles),
        log_coverage=not raw_coverage,
        coverage_threshold=connected_threshold,
    )


def out_file_option(flag: str, dest: str, help_text: str, required: bool = False) -> Callable:
    """An output file flag (``--series``, ``--plot``, ``--out``)."""
    return click.option(
        flag,
        dest,
        type=click.Path(dir_okay=False, path_type=Path),
        required=required,  # with no default given: click 8.3+ reads default=None as one
        help=help_text,
    )


def out_dir_option(help_text: str) -> Callable:
    return click.option(
        "--out",
        "out",
        type=click.Path(file_okay=False, path_type=Path),
        required=True,
        help=help_text,
    )


def apply(*decorators: Callable) -> Callable:
    """Apply several option decorators at once (in the order listed)."""

    def wrap(func: Callable) -> Callable:
        for decorator in reversed(decorators):
            func = decorator(func)
        return func

    return wrap


FLAGS = {
    "scheduler": "--scheduler",
    "series": "--series",
    "plot": "--plot",
    "coverage_threshold": "--connected-threshold",
    "band quantiles": "--band-quantiles",
}


ARGUMENT = re.compile(r"`([a-z][a-z0-9_]*)`")
r"""How a library message names an argument: in backquotes, ``\`max_runs\```."""


def as_flags(text: str, flags: dict[str, str] | None = None) -> str:
    """``text`` with every argument a library message names (:data:`ARGUMENT`) written as
    this command's flag: from ``flags``, then :data:`FLAGS`, else the argument's own name
    as click spells it (``max_runs`` -> ``--max-runs``)."""
    names = {**FLAGS, **(flags or {})}
    return ARGUMENT.sub(lambda m: names.get(m.group(1), "--" + m.group(1).replace("_", "-")), text)


def friendly_errors(flags: dict[str, str] | None = None) -> Callable:
    """Turn a :class:`ConfigError` into one line on stderr and exit status 2.

    ``flags`` maps the argument a library message starts with, or names in backquotes
    (:func:`as_flags`), to this command's flag (``{"directory": "--out"}``), on top of
    :data:`FLAGS`.
    """
    names = {**FLAGS, **(flags or {})}

    def decorate(func: Callable) -> Callable:
        @functools.wraps(func)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            try:
                return func(*args, **kwargs)
            except ConfigError as exc:
                message = str(exc)
                param = exc.param
                if param is None:  # a message that starts with a name this command maps
                    param = message.split(" ", 1)[0]
                if param in names and message.startswith(param):
                    message = names[param] + message[len(param) :]
                message = as_flags(message, names)
                click.echo(f"error: {message}", err=True)
                sys.exit(2)
            except BrokenPipeError:
                raise  # a reader such as `head` closed the pipe: not an error to report
            except OSError as exc:  # the machine, not the input: a full disk, a lost mount
                where = f"{exc.filename}: " if exc.filename else ""
                click.echo(f"error: {where}{exc.strerror or exc}", err=True)
                sys.exit(2)

        return wrapper

    return decorate


def _metavar(name: str) -> str:
    annotation = Scenario.model_fields[name].annotation
    options = [a for a in typing.get_args(annotation) if a is not type(None)]
    if len(options) == 1 and typing.get_origin(options[0]) is typing.Literal:
        annotation = options[0]  # an optional choice (map_name)
    choices = typing.get_args(annotation)
    if choices and all(isinstance(c, str) for c in choices):
        return "[" + "|".join(choices) + "]"
    if annotation in (int, int | None):
        return "INTEGER"
    if annotation in (str, str | None):
        return "FILE"
    return "FLOAT"


def scenario_options(
    func: Callable | None = None,
    *,
    fields: tuple[str, ...] = FLAG_FIELDS,
    config: bool = True,
    defaults: dict[str, str] | None = None,
) -> Callable:
    """Add ``--config FILE`` and one flag per scenario field (``--n-robots`` ...); robot
    groups, obstacles and the rendezvous point, which are lists, come from the config
    file (:data:`kinetrack.config.FILE_ONLY_FIELDS`). ``defaults`` replaces the help's
    "(default ...)" of some fields (a replay's speeds are measured from the data).

    Flags take text and are validated by the Scenario model, so every bad value gets the
    same message form as a bad file entry.
    """
    if func is None:
        return functools.partial(scenario_options, fields=fields, config=config, defaults=defaults)
    for name in reversed(fields):
        info = Scenario.model_fields[name]
        default = "" if info.default is None else f" (default {info.default})"
        if defaults and name in defaults:
            default = f" (default: {defaults[name]})"
        if info.annotation is bool:  # a switch: --line-of-sight / --no-line-of-sight
            flag = name.replace("_", "-")
            func = click.option(
                f"--{flag}/--no-{flag}", name, default=None, help=f"{info.description}{default}"
            )(func)
            continue
        func = click.option(
            f"--{name.replace('_', '-')}",
            name,
            type=str,
            default=None,
            metavar=_metavar(name),
            help=f"{info.description}{default}",
        )(func)
    if not config:
        return func
    return click.option(
        "--config",
        "config",
        type=click.Path(dir_okay=False, path_type=Path),
        default=None,
        help="scenario file (TOML, YAML or JSON); flags override it",
    )(func)


def given_flags(options: dict[str, Any]) -> dict[str, Any]:
    """Pop the scenario field flags that were given on the command line."""
    given = {name: options.pop(name) for name in FLAG_FIELDS if name in options}
    given = {k: v for k, v in given.items() if v is not None}
    for name in ("tau_fresh", "bandwidth"):
        if given.get(name, "").lower() in ("none", "default", "unlimited"):
            given[name] = None
    return given


def scenario_from_flags(options: dict[str, Any]) -> Scenario:
    """Build the scenario from ``--config`` and the field flags that were given."""
    given = given_flags(options)
    config = options.pop("config", None)
    if config is not None:
        return load_scenario(config, **given)
    return make_scenario(given)


def readable_seconds(seconds: float) -> str:
    """A duration for a person: ``under 1 s``, ``12 s``, ``4.4 min``, ``2.4 h`` or
    ``43 days``."""
    if seconds < 0.5:  # not "0 s": a study of a few short runs still takes time
        return "under 1 s"
    if seconds < 60:
        return f"{seconds:.0f} s"
    if seconds < 3600:
        return f"{seconds / 60:.2g} min"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.2g} h"
    return f"{seconds / 86400:.3g} days"


def fmt(value: float | None) -> str:
    """A number for a table cell; ``n/a`` for a missing one."""
    return "n/a" if value is None or value != value else f"{value:.4g}"


def clean_json(value: Any) -> Any:
    """JSON-safe: NaN to null, numpy scalars to Python."""
    if isinstance(value, dict):
        return {k: clean_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean_json(v) for v in value]
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
