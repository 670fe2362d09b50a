"""Gains of a control law chosen by a seeded random search over fault cases (docs/BEYOND.md, "Tuning"; the
command is ``python -m supercav_cosim.tuning``).

Search: ``--candidates`` gain sets drawn log-uniformly from :data:`SEARCH_SPACE` (per channel), then
``--refine`` more drawn around the best so far (each gain times 2^N(0, 0.35^2)).  Every candidate runs the
scenario (monolithic engine) as it is and under each fault case of :data:`TUNING_CASES`, a subset of the
limits fault-grid campaign.  A run *fails* when the vehicle leaves the envelope or misses its bound: on the
scenario itself max |z - z_d| over 8-20 s at most 0.005 m (the issue's performance floor); on a fault case
max |z - z_d| over the last 8 s at most 0.05 m (the campaign's success test).  Candidates are ranked by their
failed runs, then by the sum over the runs of max |z - z_d| over their windows (each capped at 1 m).

Selection: the best-ranked candidates are checked in turn with :func:`robustness` (each gain -50 % and +50 %,
one at a time, on the scenario) and the first whose every perturbation keeps the vehicle in the envelope is
the result.  The CSV (``--out``) lists every candidate, ranked; the result is printed as a
``[controller.<law>]`` table to paste into the scenario.  ``--robustness`` runs only the check, on the gains
the scenario records.
"""
from __future__ import annotations

import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..loop.scenario import load_scenario
from ..loop.simulation import Diverged, simulate
from ..model.parameters import ACTIVE_SPECS, SEQUENTIAL_TEST_PARAMETERS
from .metrics import tracking_errors, window_max

#: the shipped scenario the gains are tuned on (a name or a path, as load_scenario takes)
DEFAULT_SCENARIO = "limits_step_faults"
#: where the gains are drawn from, log-uniformly: name -> (low, high)
SEARCH_SPACE: dict[str, tuple[float, float]] = {
    "kappa1_1": (2.0, 16.0), "kappa1_2": (2.0, 32.0),
    "kappa2_1": (8.0, 64.0), "kappa2_2": (8.0, 96.0),
    "lambda": (30.0, 1000.0), "boundary_layer": (0.005, 0.2),
    "epsilon0": (0.1, 30.0), "gamma": (0.1, 5.0),
}
#: the fault cases every candidate runs besides the scenario itself: the fin's loss of effectiveness of
#: scenarios/campaigns/limits_fault_grid.toml at harsh offsets, at onsets before and after the cavitator's fault
TUNING_CASES: list[dict[str, Any]] = [
    {"faults.fin.effectiveness.offset": offset, "faults.fin.effectiveness.onset": onset}
    for offset in (0.3, 0.5) for onset in (2.0, 3.0, 4.0, 7.0, 13.0)]
#: (window start in s, bound in m) on the scenario itself and on a fault case
SCENARIO_BOUND = (8.0, 0.005)
CASE_BOUND = (12.0, 0.05)
#: the gains the robustness check perturbs: every gain and initial value of the law
ROBUSTNESS_GAINS = ("kappa1_1", "kappa1_2", "kappa2_1", "kappa2_2", "lambda", "gamma", "epsilon0", "rho_hat0_1",
                    "rho_hat0_2", "boundary_layer", "filter_bandwidth")
#: ftc_active's: those, the prefilter's bandwidth, the monitor's thresholds and the reconfigured law's weights
ACTIVE_ROBUSTNESS = ROBUSTNESS_GAINS + ("prefilter_bandwidth",) + tuple(
    s.name for s in ACTIVE_SPECS if s.name not in SEQUENTIAL_TEST_PARAMETERS and s.choices is None)
#: the lock case of the robustness check: the cavitator locked at 3 deg from 9 s (scenarios/campaigns/lock_in_place)
LOCK_CASE = ("faults.cavitator.stuck.enabled=true", "faults.cavitator.stuck.hold=false",
             "faults.cavitator.stuck.angle=0.0524", "faults.cavitator.stuck.onset=9.0")


def case_error(scenario_path: str | Path, law: str, overrides: list[str], settled: float) -> float:
    """max |z - z_d| over [settled, stop] of one monolithic run of ``law``; inf when it leaves the envelope."""
    s = load_scenario(scenario_path, list(overrides) + [f'simulation.laws=["{law}"]'])
    try:
        tr = simulate(s, law, "monolithic")
    except Diverged:
        return math.inf
    return window_max(tr.time, tracking_errors(tr, s, law)["z"], settled, s.stop)


def gain_overrides(law: str, gains: Mapping[str, float]) -> list[str]:
    """``--set`` overrides putting ``gains`` into the scenario's ``[controller.<law>]`` table."""
    return [f"controller.{law}.{name}={value!r}" for name, value in gains.items()]


def evaluate(scenario_path: str | Path, law: str, gains: Mapping[str, float],
             cases: list[dict[str, Any]] = TUNING_CASES) -> tuple[int, float]:
    """(failed runs, sum of the capped errors) of ``gains`` on the scenario and ``cases`` (module docstring)."""
    failed, total = 0, 0.0
    for case, (start, bound) in [({}, SCENARIO_BOUND)] + [(c, CASE_BOUND) for c in cases]:
        sets = gain_overrides(law, gains) + [f"{k}={v!r}" for k, v in case.items()]
        err = case_error(scenario_path, law, sets, start)
        failed += not err <= bound
        total += min(err, 1.0)
    return failed, total


def _evaluate(job: tuple) -> tuple[int, float]:
    return evaluate(*job)


def draw(rng: np.random.Generator, around: Mapping[str, float] | None = None) -> dict[str, float]:
    """One candidate: log-uniform in :data:`SEARCH_SPACE`, or ``around`` a candidate (times 2^N(0, 0.35^2)),
    kept in the space."""
    out = {}
    for name, (lo, hi) in SEARCH_SPACE.items():
        if around is None:
            value = math.exp(rng.uniform(math.log(lo), math.log(hi)))
        else:
            value = min(hi, max(lo, around[name] * 2.0 ** rng.normal(0.0, 0.35)))
        out[name] = float(f"{value:.3g}")  # values a scenario file can carry as they are
    return out


def robustness(scenario_path: str | Path, law: str, gains: Mapping[str, float] | None = None,
               workers: int | None = None, names: tuple[str, ...] = ROBUSTNESS_GAINS,
               overrides: tuple[str, ...] = ()) -> list[tuple[str, float, float]]:
    """Each gain ``names`` of the law (the scenario's, with ``gains`` over them) -50 % and +50 %, one at a time,
    on the scenario with ``overrides``: (gain, factor, max |e_z| over 8-20 s; inf = the vehicle left the
    envelope).  Gains at 0 or inf (a filter bandwidth of inf: no filter) have no -50 % / +50 % and are left out."""
    values = {**load_scenario(scenario_path, list(overrides)).controller_parameters(law), **(gains or {})}
    base = gain_overrides(law, gains or {}) + list(overrides)
    jobs = [(name, f) for name in names if 0.0 < values[name] < math.inf for f in (0.5, 1.5)]
    sets = [base + [f"controller.{law}.{name}={values[name] * f!r}"] for name, f in jobs]
    with ProcessPoolExecutor(max_workers=workers or os.cpu_count()) as pool:
        errors = list(pool.map(case_error, [str(scenario_path)] * len(sets), [law] * len(sets), sets,
                               [SCENARIO_BOUND[0]] * len(sets)))
    return [(name, f, e) for (name, f), e in zip(jobs, errors)]


def search(scenario_path: str | Path = DEFAULT_SCENARIO, law: str = "ftc_constrained", n_random: int = 96,
           n_refine: int = 32, seed: int = 1, workers: int | None = None,
           progress: bool = True) -> list[tuple[dict[str, float], int, float]]:
    """The random search and its refinement: (gains, failed runs, error sum) for every candidate, ranked."""
    from tqdm import tqdm
    rng = np.random.default_rng(seed)
    results: list[tuple[dict[str, float], int, float]] = []
    bar = tqdm(total=n_random + n_refine, disable=not progress, unit="candidate", file=sys.stderr)
    with ProcessPoolExecutor(max_workers=workers or os.cpu_count()) as pool:
        def run(batch):
            for g, (failed, total) in zip(batch, pool.map(_evaluate, [(str(scenario_path), law, g) for g in batch])):
                results.append((g, failed, total))
                bar.update()
            results.sort(key=lambda r: (r[1], r[2]))

        run([draw(rng) for _ in range(n_random)])
        while len(results) < n_random + n_refine:  # refine around the best so far, a batch per worker round
            k = min(workers or os.cpu_count() or 1, n_random + n_refine - len(results))
            run([draw(rng, results[0][0]) for _ in range(k)])
    bar.close()
    return results
