"""docs/BEYOND.md, "Realistic servo": the servo of the actuator block (docs/MODEL.md, "Servo") on realistic_sensors
and limits_step_faults, the laws told their servo or not, ftc_active's sequential test with each of its thresholds
halved and raised by half (false alarms on fault-free noisy flights, detection, isolation and release of locks), and
the servo campaigns.  Each function returns the section's lines with the numbers it measured (monolithic engine)."""
from __future__ import annotations

import os
import statistics
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from ..analysis.metrics import law_metrics, window_max
from ..campaigns.cases import cases, overrides
from ..campaigns.schema import load_campaign
from ..loop.catalog import campaign_dir
from ..loop.scenario import load_scenario
from ..loop.simulation import Diverged, simulate
from .campaign_findings import campaign_lines

REALISTIC_SCENARIO = "realistic_sensors"
#: the servos of realistic_sensors made ideal, or believed ideal by the laws, one actuator key set at a time
_ACTUATORS = ("fin", "cavitator")
IDEAL_SERVO = [f"actuators.{a}.natural_frequency=inf" for a in _ACTUATORS]
BELIEVED_IDEAL = [f"controller.limits.{a}.natural_frequency=inf" for a in _ACTUATORS]
EXACT_POSITIONS = [f"faults.{a}.servo.sensor.{k}=0.0" for a in _ACTUATORS for k in ("noise_std", "quantization",
                                                                                  "deadband")]
#: ftc_active's sequential test's thresholds, each halved and raised by half in the robustness table
TEST_THRESHOLDS = ("fdi.cusum_threshold", "fdi.cusum_drift", "fdi.still_band", "fdi.persistence",
                   "fdi.release_threshold", "fdi.servo_tolerance")
#: the robustness table's flights: the first fault-free draws of servo_no_fault, and locks of each kind
NO_FAULT_RUNS = 10
LOCK_RUNS = (
    ("fin", ["faults.fin.stuck.enabled=true", "faults.fin.stuck.onset=6.0", "faults.fin.stuck.end=10.0"]),
    ("fin", ["faults.fin.stuck.enabled=true", "faults.fin.stuck.hold=false", "faults.fin.stuck.angle=0.1745",
             "faults.fin.stuck.onset=9.0", "faults.fin.stuck.end=10.0"]),
    ("fin", ["faults.fin.stuck.enabled=true", "faults.fin.stuck.hold=false", "faults.fin.stuck.angle=0.0873",
             "faults.fin.stuck.onset=6.0", "faults.fin.stuck.end=10.0"]),
    ("cavitator", ["faults.cavitator.stuck.enabled=true", "faults.cavitator.stuck.onset=6.0",
                   "faults.cavitator.stuck.end=10.0"]),
    ("cavitator", ["faults.cavitator.stuck.enabled=true", "faults.cavitator.stuck.hold=false",
                   "faults.cavitator.stuck.angle=0.0524", "faults.cavitator.stuck.onset=9.0",
                   "faults.cavitator.stuck.end=10.0"]),
    ("cavitator", ["faults.cavitator.stuck.enabled=true", "faults.cavitator.stuck.hold=false",
                   "faults.cavitator.stuck.angle=-0.0873", "faults.cavitator.stuck.onset=6.0",
                   "faults.cavitator.stuck.end=10.0"]),
)
#: the lock runs end here: a second after the locks' end, enough for their release
LOCK_STOP = 11.0


def _error(name: str, sets: list[str], law: str) -> str:
    """max |z - z_d| over 12-20 s (8-20 s on limits_step_faults) of one run, or where it was lost."""
    s = load_scenario(name, sets + [f'simulation.laws=["{law}"]'])
    try:
        tr = simulate(s, law, "monolithic")
    except Diverged as d:
        return f"lost at {d.time:.2f} s"
    t0 = 8.0 if name == "limits_step_faults" else 12.0
    return f"{window_max(tr.time, tr['plant.z'] - tr['controller.z_d'], t0, s.stop):.4f} m"


def servo_rows() -> list[str]:
    """The servo, told or not: realistic_sensors and limits_step_faults (with realistic_sensors' 15 Hz servos) with
    the ideal servo, with the servo the laws know, with the servo the laws believe ideal."""
    realistic = load_scenario(REALISTIC_SCENARIO).values["faults"]
    servo = [f"actuators.{a}.natural_frequency={realistic[f'{a}.servo.natural_frequency']!r}" for a in _ACTUATORS]
    cases = (("realistic_sensors, ideal servos, exact positions", REALISTIC_SCENARIO, IDEAL_SERVO + EXACT_POSITIONS),
             ("realistic_sensors (15 Hz servos, the laws know them)", REALISTIC_SCENARIO, []),
             ("realistic_sensors, the laws believe ideal servos", REALISTIC_SCENARIO, BELIEVED_IDEAL),
             ("limits_step_faults, ideal servos", "limits_step_faults", []),
             ("limits_step_faults, 15 Hz servos the laws know", "limits_step_faults", servo),
             ("limits_step_faults, 15 Hz servos believed ideal", "limits_step_faults", servo + BELIEVED_IDEAL))
    rows = []
    for label, name, sets in cases:
        cells = [_error(name, sets, law) for law in ("ftc_constrained", "ftc_active")]
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    return rows


def _monitor_run(sets: list[str]) -> dict:
    """ftc_active's monitor on one realistic_sensors run: its locks' metrics (metrics.py ``_locks``) and how long
    it flew."""
    s = load_scenario(REALISTIC_SCENARIO, sets + ['simulation.laws=["ftc_active"]'])
    try:
        tr = simulate(s, "ftc_active", "monolithic")
    except Diverged as d:
        tr = d.trajectory
    locks = law_metrics(tr, s, "ftc_active")["locks"]
    return {**locks, "flown": float(tr.time[-1] - tr.time[0])}


def _threshold_variants() -> list[tuple[str, list[str]]]:
    base = load_scenario(REALISTIC_SCENARIO).controller_parameters("ftc_active")
    out = [("as shipped", [])]
    for name in TEST_THRESHOLDS:
        for factor in (0.5, 1.5):
            out.append((f"{name} x {factor:g}", [f"controller.ftc_active.{name}={base[name] * factor!r}"]))
    return out


def _median_max(values: list[float]) -> str:
    return f"{1e3 * statistics.median(values):.0f} / {1e3 * max(values):.0f}" if values else "-"


def threshold_rows(workers: int | None = None) -> list[str]:
    """Each threshold of the sequential test halved and raised by half: over the first NO_FAULT_RUNS fault-free
    draws of servo_no_fault, the false alarms and isolations; over the LOCK_RUNS locks, how many were isolated, the
    median and largest detection and isolation times, and the releases."""
    campaign = load_campaign(campaign_dir() / "servo_no_fault.toml")
    fault_free = [overrides(campaign, values) for values in cases(campaign)[:NO_FAULT_RUNS]]
    locks = [sets + [f"simulation.stop={LOCK_STOP}"] for _, sets in LOCK_RUNS]
    variants = _threshold_variants()
    jobs = [variant + sets for _, variant in variants for sets in fault_free + locks]
    with ProcessPoolExecutor(max_workers=workers or os.cpu_count()) as pool:
        results = list(pool.map(_monitor_run, jobs))
    per = len(fault_free) + len(locks)
    rows = []
    for i, (label, _) in enumerate(variants):
        mine = results[i * per:(i + 1) * per]
        free, locked = mine[:len(fault_free)], mine[len(fault_free):]
        seconds = sum(r["flown"] for r in free)
        alarms = sum(r["false_alarms"] for r in free)
        isolations = sum(r["false_isolations"] for r in free)
        detect = [r[a]["detection_time"] for (a, _), r in zip(LOCK_RUNS, locked) if r[a]["detection_time"] is not None]
        isolate = [r[a]["isolation_time"] for (a, _), r in zip(LOCK_RUNS, locked)
                   if r[a]["isolation_time"] is not None]
        released = [r[a]["release_time"] for (a, _), r in zip(LOCK_RUNS, locked) if r[a]["release_time"] is not None]
        lock_alarms = sum(r["false_alarms"] for r in locked)
        rows.append(f"| {label} | {seconds:.0f} | {alarms} | {isolations} | {len(isolate)} of {len(locked)} | "
                    f"{_median_max(detect)} | {_median_max(isolate)} | {len(released)} | {lock_alarms} |")
    return rows


def servo_values(campaigns: Path) -> dict[str, str]:
    """The template values of the section; the campaigns' results are read from ``campaigns``."""
    return {"servo_table": "\n".join(servo_rows()), "threshold_table": "\n".join(threshold_rows()),
            **{f"{name}_campaign": "\n".join(campaign_lines(campaigns / name))
               for name in ("servo_no_fault", "realistic_lock_in_place", "servo_rate_sweep", "servo_slow_fault")}}
