"""A campaign's table ``cases.csv``: a row per case and law, the case's values and its law's metrics flattened
into columns (``max_abs_error[12,20].z``, ``lock.fin.isolation_time``, ...), and whether it succeeded.

A case that did not finish has rows with the outcome of its record (``error``, ``crashed``, ``timed out``:
:mod:`.isolation`) and its reason in a column ``reason`` after ``success``; a case with neither metrics.json nor
a record (a run interrupted before it) is ``error``, ``not run``.  The column is there only when a row has a
reason, so a table whose cases all finished (ok or diverged) has the columns it always had."""
from __future__ import annotations

import csv
import json
import os
from pathlib import Path
from typing import Any, Mapping

from ..loop.scenario import SIGNALS
from .cases import case_id
from .isolation import read_failure
from .schema import Campaign

#: the reason of a case with neither metrics.json nor a failure record
NOT_RUN = "not run"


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
    row.update(_monitor_columns(law_metrics.get("locks") or {}))
    return row


def _monitor_columns(locks: Mapping[str, Any]) -> dict[str, Any]:
    """The columns of the locks' metrics (metrics.py ``_locks``): false isolations and alarms, feasibility, each
    lock's times (``lock.fin.isolation_time``), each slowed servo's (``slow.fin.isolation_time``)."""
    row: dict[str, Any] = {}
    if "false_isolations" in locks:  # lock.fin.isolation_time ...; feasible: level flight holdable through every lock
        held = {k: v for k, v in locks.items() if isinstance(v, dict) and not k.startswith("slow_")}
        row["false_isolations"] = locks["false_isolations"]
        for key in ("false_alarms", "residual_nonzero"):
            if key in locks:
                row[key] = locks[key]
        row["feasible"] = all(v["feasible"] for v in held.values())
        row["trim_exists"] = all(v["trim_exists"] for v in held.values())
        for actuator, lock in held.items():
            for key, v in lock.items():
                row[f"lock.{actuator}.{key}"] = v
        for name, slow in locks.items():  # slow.fin.isolation_time: a servo slowed down, and when it was seen
            if name.startswith("slow_"):
                for key, v in slow.items():
                    row[f"slow.{name[5:]}.{key}"] = v
    return row


def case_rows(campaign: Campaign, out: Path, values: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The cases.csv rows of one case (a row per law), from its files."""
    cid = case_id(values)
    base = {"case": cid, **{k: values.get(k) for k in campaign.varied}}  # a sweep case sets one key
    metrics_file = out / "cases" / cid / "metrics.json"
    if not metrics_file.is_file():
        outcome, reason = read_failure(out / "cases", cid) or ("error", NOT_RUN)
        return [{**base, "law": law, "outcome": outcome, "success": False, "reason": reason} for law in campaign.runs]
    m = json.loads(metrics_file.read_text(encoding="utf-8"))
    rows = []
    for law in campaign.runs:
        lm = m["laws"][law]
        flat = _flatten(lm)
        ok = lm["outcome"] == "ok" and all(b.holds(flat.get(b.column)) for b in campaign.success)
        rows.append({**base, "law": law, "outcome": lm["outcome"], "success": ok, **flat})
    return rows


def write_table(campaign: Campaign, out: Path, all_cases: list[dict[str, Any]]) -> Path:
    """DIR/cases.csv from the case folders, written atomically."""
    rows = [r for values in all_cases for r in case_rows(campaign, out, values)]
    fields = ["case", "law", *campaign.varied, "outcome", "success"] + (["reason"] if any("reason" in r for r in rows)
                                                                          else [])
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
