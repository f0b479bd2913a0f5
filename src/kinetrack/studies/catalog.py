"""The paper's studies (docs/model.md section 10), shipped as study files in ``bundled/``."""

from __future__ import annotations

import json
from collections.abc import Iterator
from importlib import resources
from pathlib import Path

from kinetrack.config import ConfigError, _nearest
from kinetrack.studies.spec import Study, load_study, make_study

PAPER_STUDIES = ("factorial", "factorial-lawnmower", "geometry", "base-sweeps", "coverage-sweep")
"""The bundled studies the paper's tables and figures come from (``reproduce``), in the
order it runs them."""
EXTENDED_STUDIES = (
    "heterogeneous",
    "multi-target",
    "link-loss",
    "rendezvous",
    "contacts",
    "obstacles",
    "failures",
)
"""The bundled studies beyond the paper (docs/model.md sections 14 to 16), run by
``reproduce --extended`` in this order."""
BUNDLED = PAPER_STUDIES + EXTENDED_STUDIES
"""Every bundled study (``bundled/NAME.toml``): the one list of their names."""


def bundled_path(name: str) -> Path:
    """Path of a bundled study file."""
    return Path(str(resources.files("kinetrack.studies") / "bundled" / f"{name}.toml"))


def list_studies() -> list[Study]:
    """Every bundled study, in catalog order.

    Examples
    --------
    >>> from kinetrack.studies import list_studies
    >>> [study.name for study in list_studies()][:3]
    ['factorial', 'factorial-lawnmower', 'geometry']
    """
    return [load_study(bundled_path(name)) for name in BUNDLED]


def get_study(name_or_path: str | Path) -> Study:
    """A bundled study by name, or a study file by path.

    Examples
    --------
    >>> from kinetrack.studies import get_study
    >>> factorial = get_study("factorial")
    >>> factorial.n_runs, factorial.replicates
    (2560, 10)
    """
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
QUICK_PREFIX = "(quick) "
"""How a quick variant's description starts: how a store says it holds one."""
QUICK_MARK = f"quick: {QUICK_REPLICATES} replicates, {QUICK_DURATION:g} s runs (not the full study)"
"""The mark on every figure of a report built from quick variants."""


def quick_variant(study: Study) -> Study:
    """A cheaper version of a study for smoke runs: 2 replicates, 100 s runs, every other
    sweep value (the factorial grid keeps its 4 levels, which held-out validation needs)."""
    data = study.canonical()
    data["replicates"] = QUICK_REPLICATES
    data["base"] = {**data["base"], "duration": QUICK_DURATION}
    data["sweeps"] = {k: (v[::2] if len(v) > 3 else v) for k, v in data["sweeps"].items()}
    data["description"] = QUICK_PREFIX + data["description"]
    return make_study(data, where=f"quick {study.name}: ")


READINGS: dict[str, dict[str, object]] = {
    "uninformed": {},
    "briefed": {"base": {"prior": "briefed"}},
    "uniform": {"base": {"prior": "uniform"}},
    "flood": {"protocols": ["flood"]},
}
"""Other readings of the paper's open choices (docs/model.md section 14): the prior of
robots that have not met the target, and flood against pairwise exchange. ``uninformed``
with pairwise exchange is the paper's reading (the bundled studies as they are)."""

READING_STUDIES = ("factorial", "factorial-lawnmower")
"""The bundled studies that ``reproduce --extended`` also runs under the other readings."""
READING_NAMES = tuple(name for name in READINGS if name != "uninformed")
"""The readings besides the paper's own."""


def reading_variant(study: Study, reading: str) -> Study:
    """``study`` under another model reading, named ``<study>-<reading>`` (the study itself
    for ``uninformed``).

    Examples
    --------
    >>> from kinetrack.studies import get_study, reading_variant
    >>> briefed = reading_variant(get_study("factorial"), "briefed")
    >>> briefed.name, briefed.base["prior"]
    ('factorial-briefed', 'briefed')
    """
    if reading not in READINGS:
        names = ", ".join(READINGS)
        raise ConfigError(
            f"reading must be one of {names} (got {reading!r}){_nearest(reading, READINGS)}"
        )
    change = READINGS[reading]
    if not change:
        return study
    data = study.canonical()
    data["name"] = f"{study.name}-{reading}"
    data["base"] = {**data["base"], **change.get("base", {})}  # type: ignore[dict-item]
    data["protocols"] = change.get("protocols", data["protocols"])
    data["description"] = f"({reading} reading) " + data["description"]
    return make_study(data, where=f"{reading} reading of {study.name}: ")


def _design_but_prior(study: Study) -> str:
    """``study``'s definition without its name, description and base prior."""
    data = study.canonical()
    for key in ("name", "description"):
        data.pop(key)
    data["base"] = {k: v for k, v in data["base"].items() if k != "prior"}
    return json.dumps(data, sort_keys=True)


def prior_families(studies: list[Study]) -> list[list[Study]]:
    """``studies`` in groups that may share their simulations: each study joins the
    first before it whose definition differs from its own only in the robots' prior
    (its name and description aside), such as the factorial and its ``briefed`` and
    ``uniform`` readings (:func:`~kinetrack.studies.runner.run_studies`). The groups
    come in the order of their first study.

    >>> from kinetrack.studies import get_study, reading_variant
    >>> factorial = get_study("factorial")
    >>> studies = [factorial, get_study("geometry")] + [
    ...     reading_variant(factorial, reading) for reading in ("briefed", "flood")]
    >>> [[study.name for study in family] for family in prior_families(studies)]
    [['factorial', 'factorial-briefed'], ['geometry'], ['factorial-flood']]
    """
    families: dict[str, list[Study]] = {}
    for study in studies:
        families.setdefault(_design_but_prior(study), []).append(study)
    return list(families.values())
