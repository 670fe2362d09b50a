"""What the shipped campaigns' and the tuning's tables say, for docs/BEYOND.md: success rates with their Wilson
intervals, the lock and mixed campaigns per class of case, the sensor grid, the tuning's best candidates; each read
from a ``cases.csv`` (or the tuning's CSV), none run here."""
from __future__ import annotations

import csv
import math
from pathlib import Path

from .campaign_summary import law_counts, lock_lines, wilson

#: the laws compared on the scenarios with actuator limits and on the sensor faults
LAWS = ("ftc", "backstepping", "ftc_constrained")
#: the laws of limits_step_faults and its campaigns: those, and ftc_active
LIMITS_LAWS = LAWS + ("ftc_active",)
LAW_NAME = {"ftc": "paper FTC, retuned", "backstepping": "backstepping (25)", "ftc_constrained": "ftc_constrained",
            "ftc_active": "ftc_active"}


def campaign_lines(folder: Path) -> list[str]:
    """A campaign's success table and, when it has locks, its lines over the feasible cases and the monitor's
    (campaign.py), from its cases.csv."""
    path = folder / "cases.csv"
    if not path.is_file():
        return [f"(no campaign results in {folder})"]
    rows = list(csv.DictReader(path.open()))
    laws = [law for law in LIMITS_LAWS if any(r["law"] == law for r in rows)]
    return (["| law | cases | successes | rate | 95 % interval | diverged |", "|---|---|---|---|---|---|",
             *law_rate_rows(rows)] + lock_lines(rows, laws))


def mixed_breakdown(folder: Path, slow: float = math.radians(100.0)) -> list[str]:
    """The mixed Monte Carlo per class of draw: which actuators are locked, and whether the fin is slower than
    ``slow`` (rad/s); successes of each law."""
    path = folder / "cases.csv"
    if not path.is_file():
        return []
    rows = list(csv.DictReader(path.open()))

    def kind(r):
        locked = [a for a in ("fin", "cavitator") if r[f"faults.{a}.stuck.enabled"] == "true"]
        speed = "fin below 100 deg/s" if float(r["faults.fin.rate_limit.rate"]) < slow else "fin 100-200 deg/s"
        return f"{' and '.join(locked) + ' locked' if locked else 'no lock'}, {speed}"

    laws = [law for law in LIMITS_LAWS if any(r["law"] == law for r in rows)]
    kinds = sorted(dict.fromkeys(kind(r) for r in rows))
    out = ["| draws | cases | " + " | ".join(f"{LAW_NAME[law]} successes" for law in laws) + " |",
           "|---|---|" + "---|" * len(laws)]
    for k in kinds:
        cells = [str(sum(r["success"] == "true" for r in rows if r["law"] == law and kind(r) == k)) for law in laws]
        out.append(f"| {k} | {sum(1 for r in rows if r['law'] == laws[0] and kind(r) == k)} | " + " | ".join(cells)
                   + " |")
    return out


def lock_breakdown(folder: Path) -> list[str]:
    """The lock campaign per kind of lock: successes of each law over the feasible cases of each."""
    path = folder / "cases.csv"
    if not path.is_file():
        return []
    rows = list(csv.DictReader(path.open()))

    def kind(r):
        a = "fin" if r.get("lock.fin.onset") else "cavitator"
        how = "held at its position at the onset" if r.get(f"faults.{a}.stuck.hold") == "true" else "at a given angle"
        if how != "held at its position at the onset" and a == "fin":
            how += " of 15 deg or more" if float(r["faults.fin.stuck.angle"]) >= math.radians(15.0) - 1e-3 else \
                " below 15 deg"
        ends = "permanent" if not r.get(f"lock.{a}.end") else "ending at 10 s"
        return f"{a} {how}, {ends}"

    kinds = list(dict.fromkeys(kind(r) for r in rows))
    laws = [law for law in LIMITS_LAWS if any(r["law"] == law for r in rows)]
    out = ["| lock | cases | feasible | " + " | ".join(f"{LAW_NAME[law]}: successes (of the feasible)"
                                                   for law in laws) + " |", "|---|---|---|" + "---|" * len(laws)]
    for k in kinds:
        mine = [r for r in rows if kind(r) == k]
        cells = []
        for law in laws:
            lr = [r for r in mine if r["law"] == law]
            cells.append(f"{sum(r['success'] == 'true' for r in lr)} "
                         f"({sum(r['success'] == 'true' for r in lr if r['feasible'] == 'true')})")
        first = [r for r in mine if r["law"] == laws[0]]
        out.append(f"| {k} | {len(first)} | {sum(r['feasible'] == 'true' for r in first)} | " + " | ".join(cells)
                   + " |")
    return out


def sensor_campaign_rows(folder: Path) -> tuple[list[str], list[str]]:
    """The sensor-grid campaign's cases.csv: per law, the success counts over the bias grid, and the noise
    sweep (per standard deviation and law: the outcome and max |z - z_d| over 12-20 s)."""
    path = folder / "cases.csv"
    if not path.is_file():
        return [f"| (no campaign results in {folder}) | | | | | |"], []
    rows = list(csv.DictReader(path.open()))
    noise = "sensors.theta.noise.std"
    counts = law_rate_rows([r for r in rows if not r.get(noise)])
    sweep = []
    for std in dict.fromkeys(r[noise] for r in rows if r.get(noise)):
        cells = []
        for law in LAWS:
            r = next(r for r in rows if r.get(noise) == std and r["law"] == law)
            cells.append("left the envelope" if r["outcome"] == "diverged" else
                         f"{float(r['max_abs_error[12,20].z']):.4f} m")
        sweep.append(f"| {float(std):g} ({math.degrees(float(std)):.3g} deg) | " + " | ".join(cells) + " |")
    return counts, sweep


def sensor_grid_findings(folder: Path) -> list[str]:
    """Per law, the depth biases of the sensor grid for which it succeeds at every onset, and those for which it
    fails at every onset."""
    path = folder / "cases.csv"
    if not path.is_file():
        return []
    rows = [r for r in csv.DictReader(path.open()) if r.get("sensors.z.bias.offset")]
    out = []
    for law in LAWS:
        by_offset: dict[float, set] = {}
        for r in rows:
            if r["law"] == law:
                by_offset.setdefault(float(r["sensors.z.bias.offset"]), set()).add(r["success"] == "true")
        always = [o for o, ok in sorted(by_offset.items()) if ok == {True}]
        never = [o for o, ok in sorted(by_offset.items()) if ok == {False}]
        mixed = [o for o, ok in sorted(by_offset.items()) if len(ok) == 2]
        out.append(f"{LAW_NAME[law]}: succeeds at every onset for a bias of "
                   f"{', '.join(f'{o:g}' for o in always) or 'none'} m, "
                   f"fails at every onset for {', '.join(f'{o:g}' for o in never) or 'none'} m"
                   + (f", depends on the onset for {', '.join(f'{o:g}' for o in mixed)} m" if mixed else "") + ".")
    return ["The true depth error is the bias: " + " ".join(out)]


def law_rate_rows(rows: list[dict]) -> list[str]:
    """Per law of the campaign rows: cases, successes, rate, its Wilson 95 % interval, divergences."""
    out = []
    for law in LIMITS_LAWS:
        n, ok, div, _ = law_counts(rows, law)
        if n:
            lo, hi = wilson(ok, n)
            out.append(f"| {LAW_NAME[law]} | {n} | {ok} | {ok / n:.3f} | {lo:.3f}-{hi:.3f} | {div} |")
    return out


def campaign_rows(folder: Path) -> list[str]:
    path = folder / "cases.csv"
    if not path.is_file():
        return [f"| (no campaign results in {folder}) | | | |"]
    return law_rate_rows(list(csv.DictReader(path.open())))


def failed_cases(folder: Path) -> list[str]:
    path = folder / "cases.csv"
    if not path.is_file():
        return []
    return [f"offset {r['faults.fin.effectiveness.offset']}, onset {r['faults.fin.effectiveness.onset']} s: "
            f"{r['outcome']}" + ("" if r["outcome"] == "diverged" else
                                 f", max |e_z| over 12-20 s = {float(r['max_abs_error[12,20].z']):.3f} m")
            for r in csv.DictReader(path.open()) if r["law"] == "ftc_constrained" and r["success"] != "true"]


def tuning_rows(path: Path, n: int = 8) -> list[str]:
    if not path.is_file():
        return [f"(no tuning results in {path})"]
    rows = list(csv.DictReader(path.open()))
    names = [k for k in rows[0] if k not in ("failed_runs", "error_sum")]
    out = ["| " + " | ".join(names) + " | failed runs | error sum [m] |", "|" + "---|" * (len(names) + 2)]
    out += ["| " + " | ".join(r[k] for k in names) + f" | {r['failed_runs']} | {float(r['error_sum']):.4f} |"
            for r in rows[:n]]
    return out
