"""Campaign files (``python -m supercav_cosim.campaign``, the format in :mod:`.campaign`): read, checked
against the base scenario, and held as a :class:`Campaign`."""
from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

from ..loop import catalog
from ..loop.scenario import SIGNALS, load_scenario
from ..loop.toml_tables import ScenarioError, law_list, read_header, read_toml

TOP_KEYS = {"description", "scenario", "laws", "time_limit", "grid", "sweep", "random", "success"}
DISTRIBUTIONS = {"uniform": 2, "normal": 2, "integers": 2, "choice": None}
#: metrics a success bound may name, as "<metric>.<signal>"
BOUNDED_METRICS = ("max_abs_error", "final_error", "iae", "recovery_time")
#: the file in a results folder that names the campaign run there
CAMPAIGN_RECORD = "campaign.json"
#: seconds a case may run (``time_limit``) before its process is killed and the case recorded "timed out"
DEFAULT_TIME_LIMIT = 600.0


class CampaignError(ScenarioError):
    """A bad campaign file: ``str()`` is the one line ``FILE: KEY = VALUE: reason``."""


@dataclass(frozen=True)
class Bound:
    """A success bound: the metric (in its window) below and/or above a value."""

    metric: str
    signal: str
    window: tuple[float, float] | None
    below: float | None
    above: float | None

    @property
    def column(self) -> str:
        """The cases.csv column that holds the bounded value."""
        if self.metric == "max_abs_error" and self.window is not None:
            return f"max_abs_error[{self.window[0]:g},{self.window[1]:g}].{self.signal}"
        return f"{self.metric}.{self.signal}"

    def holds(self, value: float | None) -> bool:
        if value is None or (isinstance(value, float) and not math.isfinite(value)):
            return False
        return (self.below is None or value <= self.below) and (self.above is None or value >= self.above)


@dataclass(frozen=True)
class Campaign:
    """A validated campaign file.  ``source`` and ``scenario_source`` are how the campaign and its base
    scenario are recorded in results: as given (relative to where the command ran) or by shipped name."""

    path: Path
    source: str
    description: str
    scenario: Path
    scenario_source: str
    laws: tuple[str, ...]
    grid: Mapping[str, list]
    samples: int
    seed: int
    distributions: Mapping[str, tuple[str, list]]
    success: tuple[Bound, ...]
    digest: str
    #: one-at-a-time cases: key -> values, each case the base scenario with that one key set (and sweep_with)
    sweep: Mapping[str, list] = field(default_factory=dict)
    #: values every sweep case also sets (``[sweep.with]``)
    sweep_with: Mapping[str, Any] = field(default_factory=dict)
    #: more products (``[[grid.also]]``), whose cases follow the grid's
    also: tuple[Mapping[str, list], ...] = ()
    #: seconds a case may run before its process is killed (``time_limit``; the case is "timed out")
    time_limit: float = DEFAULT_TIME_LIMIT
    #: ``--set`` overrides every case takes first (a controller FMU put in the loop: :func:`with_submission`)
    submission: tuple[str, ...] = ()
    #: the runs of each case when they are not the laws: a foreign controller's one run, by its model name
    foreign_run: str | None = None

    @property
    def runs(self) -> tuple[str, ...]:
        """What each case runs (its rows of cases.csv): the laws, or the foreign controller's one run."""
        return (self.foreign_run,) if self.foreign_run else self.laws

    @property
    def varied(self) -> list[str]:
        """The keys a case sets, in column order."""
        gridded = list(dict.fromkeys(k for g in (self.grid, *self.also) for k in g))
        swept = [k for k in [*self.sweep, *self.sweep_with] if k not in gridded]
        return gridded + list(self.distributions) + list(dict.fromkeys(swept))

    def windows(self) -> list[list[float]]:
        return [list(b.window) for b in self.success if b.window is not None]


def toml_literal(value: Any) -> str:
    """A value as a TOML literal for a ``--set`` override."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else
                                                           ("inf" if value > 0 else "-inf"))
    return repr(value)


def load_campaign(path: str | Path) -> Campaign:
    """Read and validate a campaign file.

    Parameters
    ----------
    path : str or Path
        The TOML file (layout: the module docstring), or the name of a shipped campaign.

    Returns
    -------
    Campaign

    Raises
    ------
    CampaignError
        The first problem found, as ``FILE: KEY = VALUE: reason``; a bad base scenario or a value it rejects
        is reported for the campaign file and the key.
    """
    found = catalog.find(path, "campaign")
    if found is None:
        raise CampaignError(str(path), "", None, catalog.not_found("campaign"))
    path, source = found
    text, raw = read_toml(path, source, CampaignError)
    description = read_header(raw, source, TOP_KEYS, CampaignError, tables=False)
    if not isinstance(raw.get("scenario"), str):
        raise CampaignError(source, "scenario", raw.get("scenario"), "expected the path of the base scenario")
    scenario_path, scenario_source = _base_scenario(path, source, raw["scenario"])
    try:
        base = load_scenario(scenario_path)
    except ScenarioError as e:
        raise CampaignError(source, "scenario", raw["scenario"], f"the base scenario: {e}") from None
    laws = law_list(source, "laws", raw.get("laws", list(base.laws)), CampaignError)
    time_limit = checked_time_limit(source, "time_limit", raw.get("time_limit", DEFAULT_TIME_LIMIT))

    def check(key: str, value: Any, where: str) -> None:
        try:
            load_scenario(scenario_path, [f"{key}={toml_literal(value)}", f"simulation.laws={json.dumps(laws)}"])
        except ScenarioError as e:
            raise CampaignError(source, where, value, e.reason) from None

    grid, also = _products(source, raw.get("grid", {}), check)
    sweep, sweep_with = _sweep(source, raw.get("sweep", {}), grid, check)
    samples, seed, distributions = _random(source, raw.get("random", {}), grid, sweep, check)
    success = _success(source, raw.get("success", {}))
    return Campaign(path=path, source=source, description=description, scenario=scenario_path,
                    scenario_source=scenario_source, laws=tuple(laws), grid=grid,
                    samples=samples, seed=seed, distributions=distributions, success=tuple(success),
                    digest=hashlib.sha256(text.encode()).hexdigest()[:16], sweep=sweep, sweep_with=sweep_with,
                    also=tuple(also), time_limit=time_limit,
                    foreign_run=base.foreign.model_name if base.foreign else None)


def with_submission(campaign: Campaign, sets: tuple[str, ...], run: str, time_limit: float | None = None) -> Campaign:
    """``campaign`` with the overrides ``sets`` in every case (a controller FMU in the loop in place of ours, whose
    one run is named ``run``), and another digest: its results are not those of the campaign as shipped."""
    digest = hashlib.sha256("\n".join([campaign.digest, *sets]).encode()).hexdigest()[:16]
    return replace(campaign, submission=tuple(sets), foreign_run=run, digest=digest,
                   time_limit=campaign.time_limit if time_limit is None else time_limit)


def checked_time_limit(source: str, key: str, value: Any) -> float:
    """A time limit in seconds (the file's ``time_limit``, the command's ``--time-limit``): a positive finite
    number, else CampaignError naming ``source``, ``key`` and the value."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise CampaignError(source, key, value, "expected a positive finite number of seconds")
    return float(value)


def _products(source: str, grid: Any, check) -> tuple[dict, list]:
    """[grid] and its [[grid.also]] products: each key a non-empty list of values the base scenario takes."""
    if not isinstance(grid, dict):
        raise CampaignError(source, "grid", grid, "expected a table")
    grid = dict(grid)
    also = grid.pop("also", [])
    if not isinstance(also, list) or not all(isinstance(g, dict) for g in also):
        raise CampaignError(source, "grid.also", also, "expected an array of tables ([[grid.also]])")
    for where, product in [("grid", grid)] + [(f"grid.also[{i}]", g) for i, g in enumerate(also)]:
        for key, values in product.items():
            if not isinstance(values, list) or not values:
                raise CampaignError(source, f"{where}.{key}", values, "expected a non-empty list of values")
            for v in values:
                check(key, v, f"{where}.{key}")
    return grid, also


def _sweep(source: str, sweep: Any, grid: Mapping[str, list], check) -> tuple[dict, dict]:
    """[sweep] (one key at a time, none of the grid's) and the values [sweep.with] sets in each of its cases."""
    if not isinstance(sweep, dict):
        raise CampaignError(source, "sweep", sweep, "expected a table")
    sweep = dict(sweep)
    sweep_with = sweep.pop("with", {})
    if not isinstance(sweep_with, dict):
        raise CampaignError(source, "sweep.with", sweep_with, "expected a table of values")
    for key, value in sweep_with.items():
        if key in sweep:
            raise CampaignError(source, f"sweep.with.{key}", value, "also swept")
        check(key, value, f"sweep.with.{key}")
    for key, values in sweep.items():
        if key in grid:
            raise CampaignError(source, f"sweep.{key}", values, "also in [grid]")
        if not isinstance(values, list) or not values:
            raise CampaignError(source, f"sweep.{key}", values, "expected a non-empty list of values")
        for v in values:
            check(key, v, f"sweep.{key}")
    return sweep, sweep_with


def _random(source: str, rnd: Any, grid: Mapping[str, list], sweep: Mapping[str, list],
            check) -> tuple[int, int, dict]:
    """(samples, seed, distributions) of [random]."""
    if not isinstance(rnd, dict):
        raise CampaignError(source, "random", rnd, "expected a table")
    rnd = dict(rnd)
    samples = rnd.pop("samples", 1)
    seed = rnd.pop("seed", 0)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise CampaignError(source, "random.samples", samples, "expected an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise CampaignError(source, "random.seed", seed, "expected an integer")
    distributions = {}
    for key, spec in rnd.items():
        if key in grid or key in sweep:
            raise CampaignError(source, f"random.{key}", spec, "also in [grid] or [sweep]")
        distributions[key] = _distribution(source, key, spec, check)
    if not distributions and samples != 1:
        raise CampaignError(source, "random.samples", samples, "no random keys to draw")
    return samples, seed, distributions


def _distribution(source: str, key: str, spec: Any, check) -> tuple[str, list]:
    """(kind, arguments) of one random key, ``{ uniform = [low, high] }`` and the like."""
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in DISTRIBUTIONS:
        raise CampaignError(source, f"random.{key}", spec,
                            f"expected one of {{ {' | '.join(DISTRIBUTIONS)} = [...] }}")
    kind, args = next(iter(spec.items()))
    if not isinstance(args, list) or not args or (DISTRIBUTIONS[kind] and len(args) != DISTRIBUTIONS[kind]):
        raise CampaignError(source, f"random.{key}.{kind}", args,
                            "expected [low, high]" if kind in ("uniform", "integers") else
                            "expected [mean, standard deviation]" if kind == "normal" else "expected a list")
    if kind == "choice":
        for v in args:
            check(key, v, f"random.{key}.choice")
        return kind, args
    if kind == "integers":  # a seed and the like: an integer drawn uniformly from low to high, both included
        if any(isinstance(a, bool) or not isinstance(a, int) for a in args) or args[1] < args[0]:
            raise CampaignError(source, f"random.{key}.{kind}", args, "expected two integers, low <= high")
        for v in args:
            check(key, v, f"random.{key}.{kind}")
        return kind, args
    if any(isinstance(a, bool) or not isinstance(a, (int, float)) or not math.isfinite(a) for a in args):
        raise CampaignError(source, f"random.{key}.{kind}", args, "expected two finite numbers")
    if (kind == "uniform" and args[1] < args[0]) or (kind == "normal" and args[1] < 0):
        raise CampaignError(source, f"random.{key}.{kind}", args,
                            "need low <= high" if kind == "uniform" else "need a standard deviation >= 0")
    for v in (args if kind == "uniform" else [args[0]]):
        check(key, float(v), f"random.{key}.{kind}")
    return kind, args


def _success(source: str, table: Any) -> list[Bound]:
    """The [success] bounds: ``<metric>.<signal> = { window = [t0, t1], below = x }`` (or above)."""
    if not isinstance(table, dict):
        raise CampaignError(source, "success", table, "expected a table")
    success = []
    for key, spec in table.items():
        metric, _, signal = key.partition(".")
        if metric not in BOUNDED_METRICS or signal not in SIGNALS:
            raise CampaignError(source, f"success.{key}", spec,
                                f"expected <metric>.<signal>, metric in {BOUNDED_METRICS}, signal in {SIGNALS}")
        if (not isinstance(spec, dict) or not set(spec) <= {"window", "below", "above"}
                or not ({"below", "above"} & set(spec))):
            raise CampaignError(source, f"success.{key}", spec, "expected { window = [t0, t1], below = x } (or above)")
        window = spec.get("window")
        if window is not None:
            if metric != "max_abs_error" or not (isinstance(window, list) and len(window) == 2 and all(
                    isinstance(w, (int, float)) and not isinstance(w, bool) and math.isfinite(w) for w in window)
                    and window[0] < window[1]):
                raise CampaignError(source, f"success.{key}.window", window,
                                    "expected [t0, t1] with t0 < t1 (max_abs_error only)")
            window = (float(window[0]), float(window[1]))
        bounds = {}
        for side in ("below", "above"):
            v = spec.get(side)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)):
                raise CampaignError(source, f"success.{key}.{side}", v, "expected a finite number")
            bounds[side] = None if v is None else float(v)
        success.append(Bound(metric, signal, window, bounds["below"], bounds["above"]))
    return success


def _base_scenario(path: Path, source: str, given: str) -> tuple[Path, str]:
    """(file, label) of a campaign's base scenario ``given``: a path relative to the campaign file, else a shipped
    scenario's name; the file is resolved (workers may run elsewhere), the label is not
    (:func:`~.catalog.label_of`)."""
    file = path.parent / given
    if file.is_file():
        as_given = given if os.path.isabs(given) else os.path.join(os.path.dirname(source), given)
        return file.resolve(), catalog.label_of(file, as_given)
    shipped = catalog.find(given, "scenario")
    if shipped is not None and not Path(given).is_file():
        return shipped[0].resolve(), shipped[1]
    return file.resolve(), given  # load_scenario names the missing file


def recorded_campaign(out: Path) -> Campaign:
    """The campaign ``out/campaign.json`` names (as it was named: a shipped name, or a path from where the
    campaign ran); raises CampaignError when there is no record or it names nothing here."""
    record = out / CAMPAIGN_RECORD
    try:
        named = json.loads(record.read_text(encoding="utf-8"))["campaign"]
    except (OSError, ValueError, KeyError, TypeError):
        raise CampaignError(str(record), "", None, "no campaign record here: name the campaign, "
                            "python -m supercav_cosim.campaign CAMPAIGN --summary DIR") from None
    try:
        return load_campaign(named)
    except CampaignError as e:
        raise CampaignError(str(record), "campaign", named, f"{e.reason}; name the campaign, "
                            "python -m supercav_cosim.campaign CAMPAIGN --summary DIR") from None
