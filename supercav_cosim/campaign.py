"""Fault campaigns: many runs of one scenario over a grid of values and random draws, locally or on Dask.

    python -m supercav_cosim.campaign CAMPAIGN --out DIR [--workers N] [--scheduler ADDRESS]
        [--engine cosim|monolithic] [--master c|python] [--keep-trajectories] [--quiet]
    python -m supercav_cosim.campaign [CAMPAIGN] --summary DIR
    python -m supercav_cosim.campaign --list

CAMPAIGN is a campaign file or the name of a shipped campaign (``--list``).  A campaign file::

    description = "..."
    scenario = "../paper_step_faults.toml"     # the base scenario: a path relative to this file, or a shipped name
    laws = ["ftc", "backstepping"]             # optional: default the scenario's laws
    [grid]                                     # optional: the cartesian product; keys as `run --set` takes them
    "faults.fin.effectiveness.offset" = [0.4, 0.6, 0.8]
    [[grid.also]]                              # optional: more products, their cases after the grid's
    "faults.cavitator.stuck.angle" = [0.0, 0.1]
    [sweep]                                    # optional: more cases, each one key at one value, the rest as the
    "sensors.theta.noise.std" = [1e-4, 1e-3]   # base scenario has it
    [sweep.with]                               # optional: values every sweep case also sets
    "sensors.z.bias.enabled" = false
    [random]                                   # optional: samples drawn per grid point, from the seed
    samples = 100
    seed = 1
    "plant.sigma" = { uniform = [0.0285, 0.0315] }
    "faults.fin.bias.offset" = { normal = [0.0, 0.01] }
    "faults.fin.stuck.enabled" = { choice = [true, false] }
    [success]                                  # a case succeeds when every bound holds and it did not diverge
    "max_abs_error.z" = { window = [8.0, 20.0], below = 0.05 }

A case is one set of values; it runs every law through :func:`~.run.run_scenario` with the values as
``--set`` overrides (and the success windows as ``metrics.windows``), so its metrics are those of ``run``.
Results: ``DIR/cases/<case>/metrics.json`` (and the CSVs with ``--keep-trajectories``), each case written
atomically as it finishes; ``DIR/cases.csv``, a row per case and law; ``DIR/summary.md`` and its plots.
Running the same command again resumes: finished cases are not run again (``DIR/campaign.json`` records the
campaign as it was named, and refuses another one in the same folder).  Exit status 0; 2 for a bad campaign
file (one line, nothing written); 1 when cases failed (their rows say ``error``).
"""
from __future__ import annotations

import argparse
import csv
import hashlib
import itertools
import json
import math
import os
import random
import shutil
import sys
import tempfile
try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from . import catalog
from .scenario import SIGNALS, ScenarioError, load_scenario

TOP_KEYS = {"description", "scenario", "laws", "grid", "sweep", "random", "success"}
DISTRIBUTIONS = {"uniform": 2, "normal": 2, "choice": None}
#: metrics a success bound may name, as "<metric>.<signal>"
BOUNDED_METRICS = ("max_abs_error", "final_error", "iae", "recovery_time")
CAMPAIGN_RECORD = "campaign.json"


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

    @property
    def varied(self) -> list[str]:
        """The keys a case sets, in column order."""
        gridded = list(dict.fromkeys(k for g in (self.grid, *self.also) for k in g))
        swept = [k for k in [*self.sweep, *self.sweep_with] if k not in gridded]
        return gridded + list(self.distributions) + list(dict.fromkeys(swept))

    def windows(self) -> list[list[float]]:
        return [list(b.window) for b in self.success if b.window is not None]


def _literal(value: Any) -> str:
    """A value as a TOML literal for a ``--set`` override."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else
                                                           ("inf" if value > 0 else "-inf"))
    return repr(value)


def overrides(campaign: Campaign, values: Mapping[str, Any]) -> list[str]:
    """The ``run --set`` assignments of a case."""
    sets = [f"{k}={_literal(v)}" for k, v in values.items()]
    if campaign.windows():
        sets.append(f"metrics.windows={json.dumps(campaign.windows())}")
    return sets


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
    try:
        text = path.read_text(encoding="utf-8")
        raw = tomllib.loads(text)
    except OSError as e:
        raise CampaignError(source, "", None, f"cannot be read: {e.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise CampaignError(source, "", None, f"not valid TOML: {e}") from None
    for k, v in raw.items():
        if k not in TOP_KEYS:
            raise CampaignError(source, k, v, f"unknown key (expected one of {sorted(TOP_KEYS)})")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise CampaignError(source, "description", description, "expected a string")
    if not isinstance(raw.get("scenario"), str):
        raise CampaignError(source, "scenario", raw.get("scenario"), "expected the path of the base scenario")
    scenario_path, scenario_source = _base_scenario(path, source, raw["scenario"])
    try:
        base = load_scenario(scenario_path)
    except ScenarioError as e:
        raise CampaignError(source, "scenario", raw["scenario"], f"the base scenario: {e}") from None
    laws = raw.get("laws", list(base.laws))
    if isinstance(laws, str):
        laws = [laws]
    if not isinstance(laws, list) or not laws or len(set(laws)) != len(laws):
        raise CampaignError(source, "laws", laws, "expected a list of distinct laws")

    def check(key: str, value: Any, where: str) -> None:
        try:
            load_scenario(scenario_path, [f"{key}={_literal(value)}", f"simulation.laws={json.dumps(laws)}"])
        except ScenarioError as e:
            raise CampaignError(source, where, value, e.reason) from None

    check("simulation.laws", laws, "laws")
    grid = raw.get("grid", {})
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
    sweep = dict(raw.get("sweep", {})) if isinstance(raw.get("sweep", {}), dict) else raw["sweep"]
    if not isinstance(sweep, dict):
        raise CampaignError(source, "sweep", sweep, "expected a table")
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
    rnd = dict(raw.get("random", {}))
    if not isinstance(raw.get("random", {}), dict):
        raise CampaignError(source, "random", raw["random"], "expected a table")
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
        if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in DISTRIBUTIONS:
            raise CampaignError(source, f"random.{key}", spec, f"expected one of {{ {' | '.join(DISTRIBUTIONS)} = [...] }}")
        kind, args = next(iter(spec.items()))
        if not isinstance(args, list) or not args or (DISTRIBUTIONS[kind] and len(args) != DISTRIBUTIONS[kind]):
            raise CampaignError(source, f"random.{key}.{kind}", args,
                                "expected [low, high]" if kind == "uniform" else
                                "expected [mean, standard deviation]" if kind == "normal" else "expected a list")
        if kind != "choice":
            if any(isinstance(a, bool) or not isinstance(a, (int, float)) or not math.isfinite(a) for a in args):
                raise CampaignError(source, f"random.{key}.{kind}", args, "expected two finite numbers")
            if (kind == "uniform" and args[1] < args[0]) or (kind == "normal" and args[1] < 0):
                raise CampaignError(source, f"random.{key}.{kind}", args,
                                    "need low <= high" if kind == "uniform" else "need a standard deviation >= 0")
            for v in (args if kind == "uniform" else [args[0]]):
                check(key, float(v), f"random.{key}.{kind}")
        else:
            for v in args:
                check(key, v, f"random.{key}.choice")
        distributions[key] = (kind, args)
    if not distributions and samples != 1:
        raise CampaignError(source, "random.samples", samples, "no random keys to draw")
    success = []
    table = raw.get("success", {})
    if not isinstance(table, dict):
        raise CampaignError(source, "success", table, "expected a table")
    for key, spec in table.items():
        metric, _, signal = key.partition(".")
        if metric not in BOUNDED_METRICS or signal not in SIGNALS:
            raise CampaignError(source, f"success.{key}", spec,
                                f"expected <metric>.<signal>, metric in {BOUNDED_METRICS}, signal in {SIGNALS}")
        if not isinstance(spec, dict) or not set(spec) <= {"window", "below", "above"} or not ({"below", "above"} & set(spec)):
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
    return Campaign(path=path, source=source, description=description, scenario=scenario_path,
                    scenario_source=scenario_source, laws=tuple(laws), grid=grid,
                    samples=samples, seed=seed, distributions=distributions, success=tuple(success),
                    digest=hashlib.sha256(text.encode()).hexdigest()[:16], sweep=sweep, sweep_with=sweep_with,
                    also=tuple(also))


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


def cases(campaign: Campaign) -> list[dict[str, Any]]:
    """Every case's values: the grid's product, per grid point ``samples`` draws from the seed; then the
    sweep's cases, one key at one value each."""
    rng = random.Random(campaign.seed)
    out = []
    points = [(list(g), point) for g in (campaign.grid, *campaign.also)
              for point in itertools.product(*(g[k] for k in g))]
    for keys, point in points:
        for _ in range(campaign.samples if campaign.distributions else 1):
            values = dict(zip(keys, point))
            for key, (kind, args) in campaign.distributions.items():
                if kind == "uniform":
                    values[key] = rng.uniform(args[0], args[1])
                elif kind == "normal":
                    values[key] = rng.gauss(args[0], args[1])
                else:
                    values[key] = args[rng.randrange(len(args))]
            out.append(values)
    out += [{**campaign.sweep_with, key: v} for key, values in campaign.sweep.items() for v in values]
    return out


def case_id(values: Mapping[str, Any]) -> str:
    """A stable name for a case: a hash of its values."""
    return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()[:12]


# ---------------------------------------------------------------------------------------------
# Running
# ---------------------------------------------------------------------------------------------
def run_case(campaign: Campaign, values: Mapping[str, Any], out: Path, engine: str, keep_trajectories: bool,
             fmu_dir: str | None, master: str = "c") -> str:
    """Run one case (every law) into ``out/cases/<case>/``, atomically; return its id.  Runs in a worker."""
    from .run import run_scenario

    cid = case_id(values)
    final = out / "cases" / cid
    if (final / "metrics.json").is_file():
        return cid
    tmp = Path(tempfile.mkdtemp(prefix=f".{cid}.{os.getpid()}.", dir=out / "cases"))
    try:
        laws = f"simulation.laws={json.dumps(list(campaign.laws))}"
        folder = run_scenario(campaign.scenario, tmp, engine, overrides=overrides(campaign, values) + [laws],
                              quiet=True, fmu_dir=fmu_dir, source=campaign.scenario_source, master=master,
                              csv=keep_trajectories)
        metrics = json.loads((folder / "metrics.json").read_text(encoding="utf-8"))
        metrics["case"] = {"id": cid, "values": dict(values)}
        for f in folder.iterdir():
            if f.suffix == ".csv" and keep_trajectories:
                os.replace(f, tmp / f.name)
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
        shutil.rmtree(folder)
        os.replace(tmp, final)
        final.with_suffix(".error").unlink(missing_ok=True)  # an earlier attempt's error no longer stands
    except BaseException as e:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(e, Exception):
            final.with_suffix(".error").write_text(f"{type(e).__name__}: {e}\n", encoding="utf-8")
        raise
    return cid


def _flatten(law_metrics: Mapping[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {"fault_onset": law_metrics.get("fault_onset")}
    for fault, onset in (law_metrics.get("fault_onsets") or {}).items():  # fault_onset.faults.fin.bias: each fault's
        row[f"fault_onset.{fault}"] = onset
    for key in ("final_error", "iae", "recovery_time", "peak_deflection"):
        for s, v in (law_metrics.get(key) or {}).items():
            row[f"{key}.{s}"] = v
    for s, v in law_metrics.get("max_abs_error_run", {}).items():  # max_abs_error.z: the whole run
        row[f"max_abs_error.{s}"] = v
    for column, quality in (law_metrics.get("commands") or {}).items():  # total_variation[0,2].controller.delta_f_cmd
        for w in [None] + quality["windows"]:
            q, where = (quality, "") if w is None else (w, f"[{w['window'][0]:g},{w['window'][1]:g}]")
            for key in ("total_variation", "time_at_rate_limit", "time_at_magnitude_limit"):
                row[f"{key}{where}.{column}"] = q[key]
    for w in law_metrics.get("max_abs_error", []):
        for s in SIGNALS:
            row[f"max_abs_error[{w['window'][0]:g},{w['window'][1]:g}].{s}"] = w.get(s)
    locks = law_metrics.get("locks") or {}
    if "false_isolations" in locks:  # lock.fin.isolation_time ...; feasible: a level trim at every lock
        row["false_isolations"] = locks["false_isolations"]
        row["feasible"] = all(v["feasible"] for k, v in locks.items() if k != "false_isolations")
        for actuator, lock in locks.items():
            if actuator != "false_isolations":
                for key, v in lock.items():
                    row[f"lock.{actuator}.{key}"] = v
    return row


def case_rows(campaign: Campaign, out: Path, values: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The cases.csv rows of one case (a row per law), from its files."""
    cid = case_id(values)
    base = {"case": cid, **{k: values.get(k) for k in campaign.varied}}  # a sweep case sets one key
    metrics_file = out / "cases" / cid / "metrics.json"
    if not metrics_file.is_file():
        return [{**base, "law": law, "outcome": "error", "success": False} for law in campaign.laws]
    m = json.loads(metrics_file.read_text(encoding="utf-8"))
    rows = []
    for law in campaign.laws:
        lm = m["laws"][law]
        flat = _flatten(lm)
        ok = lm["outcome"] == "ok" and all(b.holds(flat.get(b.column)) for b in campaign.success)
        rows.append({**base, "law": law, "outcome": lm["outcome"], "success": ok, **flat})
    return rows


def write_table(campaign: Campaign, out: Path, all_cases: list[dict[str, Any]]) -> Path:
    """DIR/cases.csv from the case folders, written atomically."""
    rows = [r for values in all_cases for r in case_rows(campaign, out, values)]
    fields = ["case", "law", *campaign.varied, "outcome", "success"]
    for r in rows:
        fields += [k for k in r if k not in fields]
    partial = out / ".cases.csv.tmp"
    with open(partial, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=fields, restval="")
        w.writeheader()
        w.writerows({k: ("" if v is None else str(v).lower() if isinstance(v, bool) else v) for k, v in r.items()}
                    for r in rows)
    os.replace(partial, out / "cases.csv")
    return out / "cases.csv"


def _worker_case(args):
    campaign, values, out, engine, keep, fmu_dir, master = args
    return run_case(campaign, values, Path(out), engine, keep, fmu_dir, master)


def run_campaign(campaign: Campaign, out: str | Path, workers: int | None = None, scheduler: str | None = None,
                 engine: str = "cosim", keep_trajectories: bool = False, quiet: bool = True,
                 master: str = "c") -> tuple[int, int]:
    """Run every case not yet finished in ``out``; return (finished, failed).  ``master``: the co-simulation's
    stepping loop (:func:`~.loop.simulate`).

    Raises
    ------
    CampaignError
        ``out`` holds another campaign.
    """
    from .fmus import build_fmus, fmus_are_current
    from .project import BUILD_DIR

    out = Path(out)
    record = out / CAMPAIGN_RECORD
    if record.is_file():
        held = json.loads(record.read_text(encoding="utf-8"))
        if held.get("digest") != campaign.digest:
            raise CampaignError(str(campaign.path), "--out", str(out),
                                f"the folder holds another campaign ({held.get('campaign')}); use another folder")
    (out / "cases").mkdir(parents=True, exist_ok=True)
    record.write_text(json.dumps({"campaign": campaign.source, "digest": campaign.digest}) + "\n", encoding="utf-8")
    for leftover in (out / "cases").glob(".*"):  # cases in flight when a run was killed
        shutil.rmtree(leftover, ignore_errors=True)
    all_cases = cases(campaign)
    todo = [v for v in all_cases if not (out / "cases" / case_id(v) / "metrics.json").is_file()]
    fmu_dir = None
    if engine == "cosim":
        fmu_dir = str(BUILD_DIR)
        if not fmus_are_current(fmu_dir):
            build_fmus(fmu_dir)
    jobs = [(campaign, v, str(out), engine, keep_trajectories, fmu_dir, master) for v in todo]
    failed = 0
    progress = _progress(len(all_cases), len(all_cases) - len(todo), quiet)
    try:
        if scheduler:
            from dask.distributed import Client, as_completed
            with Client(scheduler) as client:
                futures = client.map(_worker_case, jobs, pure=False)
                for fut in as_completed(futures):
                    failed += fut.status != "finished"
                    progress(failed)
        else:
            from concurrent.futures import ProcessPoolExecutor, as_completed as done
            with ProcessPoolExecutor(max_workers=workers or os.cpu_count()) as pool:
                for fut in done([pool.submit(_worker_case, j) for j in jobs]):
                    failed += fut.exception() is not None
                    progress(failed)
    finally:
        write_table(campaign, out, all_cases)
    summarise(out, campaign)
    return len(all_cases) - failed, failed


def _progress(total: int, done: int, quiet: bool):
    from tqdm import tqdm
    bar = tqdm(total=total, initial=done, disable=quiet, unit="case", file=sys.stderr)

    def update(failed: int) -> None:
        bar.set_postfix(failed=failed, refresh=False)
        bar.update(1)
    return update


# ---------------------------------------------------------------------------------------------
# Summary
# ---------------------------------------------------------------------------------------------
def wilson(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval of a success rate (95 % by default)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def law_counts(rows: list[Mapping[str, str]], law: str) -> tuple[int, int, int, int]:
    """(cases, successes, diverged, errors) of ``law`` among the rows of a cases.csv."""
    mine = [r for r in rows if r["law"] == law]
    return (len(mine), sum(r["success"] == "true" for r in mine), sum(r["outcome"] == "diverged" for r in mine),
            sum(r["outcome"] == "error" for r in mine))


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


def lock_lines(rows: list[Mapping[str, str]], laws: list[str]) -> list[str]:
    """The summary's lines on locked actuators: success over the cases whose locks all have a level trim (the
    feasible ones, model/trim.py), and the monitor's detection, isolation and release times and false
    isolations; nothing when no case has the columns."""
    if not any(r.get("feasible") for r in rows):
        return []
    if not any(r.get(f"lock.{a}.onset") for r in rows for a in ("fin", "cavitator")):
        counts = {law: sum(int(float(r.get("false_isolations") or 0)) for r in rows if r["law"] == law)
                  for law in laws}
        return ["", "No actuator locks in these cases; false isolations (an actuator isolated as locked by "
                "ftc_active's monitor): " + ", ".join(f"{law} {n}" for law, n in counts.items()) + "."]
    feasible = [r for r in rows if r.get("feasible") == "true"]
    lines = ["", "Over the feasible cases (every locked actuator's deflection at the lock has a level trim within "
             "the other's limit, model/trim.py):", "",
             "| law | feasible cases | success | rate | 95 % interval (Wilson) | diverged |", "|---|---|---|---|---|---|"]
    for law in laws:
        n, ok, diverged, _ = law_counts(feasible, law)
        lo, hi = wilson(ok, n)
        lines.append(f"| {law} | {n} | {ok} | {ok / max(1, n):.3f} | {lo:.3f}-{hi:.3f} | {diverged} |")
    lines += ["", "The monitor (ftc_active; the other laws have none): times after the lock's onset (release: after "
              "its end), over the cases where it happened; false isolations: an actuator isolated while not locked.",
              "", "| law | actuator | locks | detected | median / max detection [s] | isolated | "
              "median / max isolation [s] | released (of the ended locks) | false isolations |",
              "|---|---|---|---|---|---|---|---|---|"]
    for law in laws:
        lr = [r for r in rows if r["law"] == law]
        false = sum(int(float(r.get("false_isolations") or 0)) for r in lr)
        for actuator in ("fin", "cavitator"):
            locks = [r for r in lr if r.get(f"lock.{actuator}.onset")]
            if not locks:
                continue
            cells = []
            for key in ("detection_time", "isolation_time"):
                v = sorted(float(r[f"lock.{actuator}.{key}"]) for r in locks if r.get(f"lock.{actuator}.{key}"))
                cells += [str(len(v)), f"{v[len(v) // 2]:.3f} / {v[-1]:.3f}" if v else "-"]
            ended = [r for r in locks if r.get(f"lock.{actuator}.end")]
            released = sum(1 for r in ended if r.get(f"lock.{actuator}.release_time"))
            lines.append(f"| {law} | {actuator} | {len(locks)} | {' | '.join(cells)} | {released} of {len(ended)} | "
                         f"{false} |")
    return lines


def summarise(out: str | Path, campaign: Campaign | None = None) -> Path:
    """DIR/summary.md and its plots from DIR/cases.csv (the campaign: ``campaign``, else the one
    DIR/campaign.json names)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    out = Path(out)
    if campaign is None:
        campaign = recorded_campaign(out)
    with open(out / "cases.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    # the sweep's cases (one key set, none of the grid's) are summarised on their own, after the rest
    swept = [r for r in rows if any(r.get(k) for k in campaign.sweep)]
    rows = [r for r in rows if r not in swept]
    laws = list(campaign.laws)
    lines = [f"# Campaign {campaign.path.stem}", "", campaign.description, "",
             f"Base scenario `{campaign.scenario_source}`; {len(rows) // max(1, len(laws))} cases"
             + (f" (and {len(swept) // max(1, len(laws))} of the sweep, below)" if swept else "") + ", laws "
             f"{', '.join(laws)}. Success: no divergence and "
             + (", ".join(f"{b.column} {'<= ' + format(b.below, 'g') if b.below is not None else ''}"
                          f"{' >= ' + format(b.above, 'g') if b.above is not None else ''}" for b in campaign.success)
                or "nothing else") + ".", "",
             "| law | cases | success | rate | 95 % interval (Wilson) | diverged | errors |", "|---|---|---|---|---|---|---|"]
    for law in laws:
        n, ok, diverged, errors = law_counts(rows, law)
        lo, hi = wilson(ok, n)
        lines.append(f"| {law} | {n} | {ok} | {ok / max(1, n):.3f} | {lo:.3f}-{hi:.3f} | {diverged} | {errors} |")
    lines += lock_lines(rows, laws)
    metric = campaign.success[0].column if campaign.success else "iae.z"

    def value(r, key):
        try:
            return float(r[key])
        except (KeyError, ValueError):
            return math.nan

    dims = [k for k, v in campaign.grid.items() if len(v) > 1]  # the grid's dimensions
    if len(dims) == 2 and not campaign.distributions and not campaign.also:
        kx, ky = dims
        xs, ys = campaign.grid[kx], campaign.grid[ky]
        fig, axes = plt.subplots(1, len(laws), figsize=(5.5 * len(laws), 4.2), squeeze=False)
        for ax, law in zip(axes[0], laws):
            grid = np.full((len(ys), len(xs)), np.nan)
            good = np.zeros_like(grid, dtype=bool)
            for r in (r for r in rows if r["law"] == law):
                i, j = ys.index(type(ys[0])(float(r[ky]))), xs.index(type(xs[0])(float(r[kx])))
                grid[i, j] = value(r, metric)
                good[i, j] = r["success"] == "true"
            im = ax.imshow(np.log10(grid), origin="lower", aspect="auto", cmap="viridis")
            for i in range(len(ys)):
                for j in range(len(xs)):
                    ax.text(j, i, "o" if good[i, j] else "x", ha="center", va="center", fontsize=7,
                            color="white" if good[i, j] else "red")
            ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs], fontsize=7)
            ax.set_yticks(range(len(ys)), [f"{y:g}" for y in ys], fontsize=7)
            ax.set_xlabel(kx, fontsize=8)
            ax.set_ylabel(ky, fontsize=8)
            ax.set_title(f"{law}: log10 {metric} (o = success)", fontsize=9)
            fig.colorbar(im, ax=ax)
        fig.tight_layout()
        fig.savefig(out / "heatmap.png", dpi=90)
        plt.close(fig)
        lines += ["", "![heatmap](heatmap.png)", ""]
    else:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for law in laws:
            lr = [r for r in rows if r["law"] == law]
            for ax, key in zip(axes, ("recovery_time.z", metric)):
                # of the runs that stayed in the envelope; a fraction of all the law's cases
                v = np.sort([x for x in (value(r, key) for r in lr if r["outcome"] == "ok") if math.isfinite(x)])
                if len(v):
                    ax.step(np.concatenate([[0.0], v]), np.arange(0, len(v) + 1) / len(lr), where="post",
                            label=law)
                ax.set_xlabel(f"{key} [s]" if key.startswith("recovery") else f"{key} [m]")
                ax.set_ylabel("fraction of all cases <= x")
                ax.grid(alpha=0.3)
        axes[1].set_xscale("log")
        if axes[0].get_legend_handles_labels()[0]:
            axes[0].legend()
        fig.tight_layout()
        fig.savefig(out / "cdf.png", dpi=90)
        plt.close(fig)
        lines += ["", "Empirical CDFs over all cases; a case that diverged, or never recovered within the scenario's "
                  "tolerance, never reaches the curve (so each curve ends below 1):", "",
                  "![cdf](cdf.png)", ""]
    for key in campaign.sweep:
        fixed = ", ".join(f"{k} = {_literal(v)}" for k, v in campaign.sweep_with.items())
        lines += ["", f"Sweep of `{key}` (the rest as the base scenario{', with ' + fixed if fixed else ''}): "
                  "success (o) or not (x, d = diverged), and "
                  f"{metric} in m, per law:", "", "| " + key + " | " + " | ".join(laws) + " |",
                  "|---" * (1 + len(laws)) + "|"]
        for v in campaign.sweep[key]:
            cells = []
            for law in laws:
                r = next((r for r in swept if r["law"] == law and r.get(key) and float(r[key]) == float(v)), None)
                if r is None:
                    cells.append("")
                else:
                    mark = "o" if r["success"] == "true" else ("d" if r["outcome"] == "diverged" else "x")
                    cells.append(f"{mark} {value(r, metric):.3g}")
            lines.append((f"| {v:g} | " if isinstance(v, float) else f"| {v} | ") + " | ".join(cells) + " |")
    (out / "summary.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return out / "summary.md"


def main(argv: list[str] | None = None, prog: str = "python -m supercav_cosim.campaign") -> int:
    from .cosim.master import MASTERS

    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    p.add_argument("campaign", nargs="?", metavar="CAMPAIGN",
                   help="a campaign file, or the name of a shipped campaign (--list)")
    p.add_argument("--list", action="store_true", help="list the shipped scenarios and campaigns, and exit")
    p.add_argument("--out", metavar="DIR")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: the cores)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on an existing Dask distributed cluster")
    p.add_argument("--engine", choices=("cosim", "monolithic"), default="cosim")
    p.add_argument("--master", choices=MASTERS, default="c",
                   help="the co-simulation's stepping loop: in C (default) or in Python (the reference)")
    p.add_argument("--keep-trajectories", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--summary", metavar="DIR", help="redraw DIR/summary.md and its plots from DIR/cases.csv (of "
                   "CAMPAIGN, or of the campaign DIR/campaign.json names)")
    args = p.parse_args(argv)
    if args.list:
        print(catalog.listing())
        return 0
    try:
        if args.summary:
            print(summarise(args.summary, load_campaign(args.campaign) if args.campaign else None))
            return 0
        if not args.campaign or not args.out:
            p.error("CAMPAIGN and --out DIR are needed (or --summary DIR)")
        if args.workers is not None and args.workers < 1:
            raise CampaignError(args.campaign, "--workers", args.workers, "expected a number >= 1")
        campaign = load_campaign(args.campaign)
        done, failed = run_campaign(campaign, args.out, args.workers, args.scheduler, args.engine,
                                    args.keep_trajectories, args.quiet, args.master)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: finished cases are kept; run the same command again to resume", file=sys.stderr)
        return 130
    if not args.quiet:
        print(f"{done} cases finished, {failed} failed; {Path(args.out) / 'cases.csv'}, {Path(args.out) / 'summary.md'}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
