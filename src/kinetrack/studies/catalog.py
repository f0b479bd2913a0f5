"""The paper's studies (docs/model.md section 10), shipped as study files in ``bundled/``."""

from __future__ import annotations

from collections.abc import Iterator
from importlib import resources
from pathlib import Path

from kinetrack.config import ConfigError, _nearest
from kinetrack.studies.spec import Study, load_study, make_study

BUNDLED = ("base-sweeps", "coverage-sweep", "factorial", "factorial-lawnmower", "geometry")


def bundled_path(name: str) -> Path:
    """Path of a bundled study file."""
    return Path(str(resources.files("kinetrack.studies") / "bundled" / f"{name}.toml"))


def list_studies() -> list[Study]:
    """Every bundled study, in catalog order."""
    return [load_study(bundled_path(name)) for name in BUNDLED]


def get_study(name_or_path: str | Path) -> Study:
    """A bundled study by name, or a study file by path."""
    text = str(name_or_path)
    if text in BUNDLED:
        return load_study(bundled_path(text))
    path = Path(text)
    if path.suffix.lower() in (".toml", ".yaml", ".yml", ".json") or path.exists():
        study = load_study(path)
        if study.name in BUNDLED and study.fingerprint() != get_study(study.name).fingerprint():
            raise ConfigError(
                f"{path.name}: name {study.name!r} belongs to a bundled study, and this file "
                "defines another; give it a name of its own"
            )
        return study
    names = ", ".join(BUNDLED)
    raise ConfigError(
        f"study must be one of {names} or a study file (got {text!r}){_nearest(text, BUNDLED)}"
    )


def factorial_levels() -> Iterator[dict[str, float]]:
    """The factorial's 256 conditions as field dicts, in condition order."""
    for _, fields in get_study("factorial").iter_overrides():
        yield fields


QUICK_REPLICATES = 2
QUICK_DURATION = 100.0


def quick_variant(study: Study) -> Study:
    """A cheaper version of a study for smoke runs: 2 replicates, 100 s runs, every other
    sweep value (the factorial grid keeps its 4 levels, which held-out validation needs)."""
    data = study.canonical()
    data["replicates"] = QUICK_REPLICATES
    data["base"] = {**data["base"], "duration": QUICK_DURATION}
    data["sweeps"] = {k: (v[::2] if len(v) > 3 else v) for k, v in data["sweeps"].items()}
    data["description"] = "(quick) " + data["description"]
    return make_study(data, where=f"quick {study.name}: ")
