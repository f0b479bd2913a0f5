"""One message form for bad input: :class:`ConfigError` and the helpers that build it.

Every validation problem is one line naming the field, the allowed range and the value
given (``"comm_radius must be > 0 (got -1.0)"``); these helpers turn pydantic's errors and
unreadable files into that form. Used by :mod:`kinetrack.config` and the study loader.
"""

from __future__ import annotations

import difflib
import json
import reprlib
import signal
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

SEED_LIMIT = 2**63
"""Seeds are integers in ``[0, 2**63)``: what numpy's SeedSequence and Parquet's int64
columns both hold."""

LENGTH_LIMIT = 1e9
"""Largest length [m] or speed [m/s] a scenario accepts: keeps areas and distances finite
and positions resolvable in float64."""


class ConfigError(ValueError):
    """A user-supplied parameter is invalid; the message names field, range and value.

    ``param`` names the argument the message starts with (for example ``"directory"``),
    so that a command line can say which flag it was (``--out``).

    Examples
    --------
    >>> from kinetrack import ConfigError, make_scenario
    >>> try:
    ...     make_scenario(comm_radius=-1.0)
    ... except ConfigError as error:
    ...     print(error)
    comm_radius must be > 0 (got -1.0)
    """

    def __init__(self, message: str, param: str | None = None) -> None:
        super().__init__(message)
        self.param = param


def check_seed(seed: object, name: str = "seed") -> int:
    """Refuse a seed that is not a whole number in ``[0, 2**63)``; return it as int."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ConfigError(f"{name} must be a whole number in [0, 2**63) (got {seed!r})")
    if not 0 <= int(seed) < SEED_LIMIT:
        raise ConfigError(f"{name} must be >= 0 and < 2**63 (got {seed})")
    return int(seed)


def require_count(name: str, value: int | None, minimum: int = 1) -> None:
    """Refuse a count below ``minimum`` (None means "use the default")."""
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ConfigError(f"{name} must be a whole number >= {minimum} (got {value!r})")
    if value < minimum:
        raise ConfigError(f"{name} must be >= {minimum} (got {value})")


def _nearest(name: str, choices: list[str] | tuple[str, ...]) -> str:
    close = difflib.get_close_matches(str(name), list(choices), n=1, cutoff=0.6)
    return f"; did you mean '{close[0]}'?" if close else ""


def describe_validation_error(
    exc: ValidationError, choices: tuple[str, ...] | list[str], where: str = ""
) -> str:
    """Turn pydantic's first error into one line: field, allowed range, value given."""
    err = exc.errors(include_url=False)[0]
    loc = ".".join(str(p) for p in err.get("loc", ()) if not isinstance(p, int))
    name = f"{where}{loc}" if loc else where.rstrip(".")
    kind = err["type"]
    ctx = err.get("ctx") or {}
    got = err.get("input")
    ops = {
        "greater_than": ">",
        "greater_than_equal": ">=",
        "less_than": "<",
        "less_than_equal": "<=",
    }
    shown = _show(got)
    if kind == "missing":
        return f"{name} is required"
    if kind == "extra_forbidden":
        return f"{where}unknown field '{loc}'{_nearest(loc.split('.')[-1], choices)}"
    if kind in ops:
        bound = next(iter(ctx.values()))
        return f"{name} must be {ops[kind]} {bound:g} (got {shown})"
    if kind == "literal_error":
        allowed = ctx.get("expected", "")
        options = _literal_options(allowed)
        return f"{name} must be one of {allowed} (got {shown}){_nearest(str(got)[:100], options)}"
    if kind == "value_error":
        msg = str(ctx.get("error", err["msg"]))
        return f"{where}{msg}" if where else msg
    if kind in ("int_parsing", "int_from_float", "int_type", "int_parsing_size"):
        return f"{name} must be a whole number (got {shown})"
    if kind in ("tuple_type", "list_type"):
        return f"{name} must be a list (got {shown})"
    if kind in ("string_type", "string_too_short"):
        return f"{name} must be non-empty text (got {shown})"
    if kind in ("dict_type", "model_type"):
        return f"{name} must be a table (got {shown})"
    if kind in ("float_parsing", "float_type", "finite_number"):
        return f"{name} must be a finite number (got {shown})"
    return f"{name}: {err['msg']} (got {shown})"


SHOWN_CHARACTERS = 60


def _shower() -> reprlib.Repr:
    shower = reprlib.Repr()
    shower.maxlevel, shower.maxdict, shower.maxlist, shower.maxtuple = 3, 4, 6, 6
    shower.maxset = shower.maxfrozenset = shower.maxdeque = shower.maxarray = 6
    shower.maxstring, shower.maxother, shower.maxlong = SHOWN_CHARACTERS, SHOWN_CHARACTERS, 40
    return shower


SHOWER = _shower()


def _show(value: Any) -> str:
    """A given value as the user typed it (numbers bare, other text quoted), cut to
    ``SHOWN_CHARACTERS`` so that a message stays one readable line. Only a bounded prefix
    of a value is ever formatted (a nested or aliased value is not expanded)."""
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            text = repr(value)
        else:
            text = value
    elif value is None or isinstance(value, (bool, int, float, np.number)):
        text = repr(value)
    else:  # a list or table: a bounded prefix, however large or aliased it is
        text = SHOWER.repr(value)
    if len(text) > SHOWN_CHARACTERS:
        text = f"{text[: SHOWN_CHARACTERS - 10]}... ({len(text)} characters)"
    return text


def _literal_options(expected: str) -> list[str]:
    return [part.strip(" '\"") for part in expected.replace(" or ", ",").split(",") if part.strip()]


def read_text_file(path: Path, what: str) -> str:
    """The UTF-8 text of ``path``, or one :class:`ConfigError` saying why it cannot be read."""
    if not path.exists():
        raise ConfigError(f"{what} {str(path)!r} does not exist")
    if not path.is_file():
        raise ConfigError(f"{what} {str(path)!r} is not a file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{what} {str(path)!r} cannot be read ({exc.strerror})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{what} {str(path)!r} is not UTF-8 text (byte {exc.start}); "
            "give a TOML, YAML or JSON file"
        ) from None


MAX_DEPTH = 32
"""Deepest nesting of lists and tables a file may hold."""
MAX_VALUES = 1_000_000
"""Most values a file may hold once YAML aliases are expanded (a billion-laughs file
holds a few lines and billions of values)."""


def check_shape(data: Any, name: str) -> None:
    """Refuse ``data`` nested deeper than :data:`MAX_DEPTH`, or holding more than
    :data:`MAX_VALUES` values with shared (aliased) parts counted each time they appear;
    the count is made without expanding anything."""
    sizes: dict[int, int] = {}
    stack: list[tuple[Any, int, bool]] = [(data, 0, False)]
    while stack:
        node, depth, finished = stack.pop()
        children = list(node.values()) if isinstance(node, dict) else node
        if finished:
            size = 1 + len(children) * isinstance(node, dict)
            size += sum(sizes.get(id(c), 1) for c in children)
            sizes[id(node)] = size
            if size > MAX_VALUES:
                raise ConfigError(
                    f"{name}: holds more than {MAX_VALUES:,} values once its YAML aliases "
                    "are expanded; give the values themselves"
                )
            continue
        if id(node) in sizes:
            continue
        if depth >= MAX_DEPTH:
            raise ConfigError(f"{name}: lists and tables nest deeper than {MAX_DEPTH} levels")
        stack.append((node, depth, True))
        for child in children:
            if isinstance(child, (dict, list, tuple)) and id(child) not in sizes:
                stack.append((child, depth + 1, False))


def read_yaml(text: str, name: str) -> Any:
    """YAML through ``safe_load`` (aliases shared, not copied), then :func:`check_shape`."""
    import yaml

    try:
        data = yaml.safe_load(text)
    except RecursionError:
        raise ConfigError(f"{name}: lists and tables nest too deeply") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{name}: cannot parse YAML: {exc}".replace("\n", " ")) from None
    check_shape(data, name)
    return data


def read_mapping(path: str | Path, what: str = "config file") -> dict[str, Any]:
    """Read a TOML, YAML or JSON file into a dict, with one clear error on failure."""
    path = Path(path)
    suffix = path.suffix.lower()
    text = read_text_file(path, what)
    try:
        if suffix == ".toml":
            import tomllib

            data = tomllib.loads(text)
        elif suffix in (".yaml", ".yml"):
            data = read_yaml(text, path.name)
        elif suffix == ".json":
            data = json.loads(text)
        else:
            raise ConfigError(
                f"{path.name}: file type must be one of .toml, .yaml, .yml, .json (got {suffix!r})"
            )
    except ConfigError:
        raise
    except RecursionError:
        raise ConfigError(f"{path.name}: lists and tables nest too deeply") from None
    except Exception as exc:  # parser errors differ by format; report them alike
        raise ConfigError(
            f"{path.name}: cannot parse {suffix[1:].upper()}: {exc}".replace("\n", " ")
        ) from None
    check_shape(data, path.name)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path.name}: must hold a table of fields (got {type(data).__name__})")
    return data


class EngineError(RuntimeError):
    """The kernel reported a state it cannot continue from (a status flag)."""


class StudyStopped(KeyboardInterrupt):
    """A study was stopped by SIGINT or SIGTERM; every finished run was saved.

    ``saved`` of ``total`` runs are in ``directory``; the same call resumes.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.saved = 0
        self.total = 0
        self.directory: Path | None = None

    def describe(self) -> str:
        if self.directory is None:  # stopped before or after the runs themselves
            name = signal.Signals(self.signum).name
            return f"stopped by {name}; every finished run is saved: the same command resumes"
        return (
            f"stopped by {signal.Signals(self.signum).name}: {self.saved} of {self.total} runs "
            f"are saved in {self.directory}; run the same command again to resume"
        )
