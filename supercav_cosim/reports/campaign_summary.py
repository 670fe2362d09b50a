"""A campaign's summary: ``summary.md`` (successes per law with Wilson intervals, locks, sweeps) and its
plots, from ``cases.csv`` (``python -m supercav_cosim.campaign`` draws it after the cases, and again with
``--summary``)."""
from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Mapping

from ..analysis.scoring import wilson  # noqa: F401 - the reports' and tests' name for it
from ..campaigns.schema import Campaign, recorded_campaign, toml_literal
from .figures import pyplot
from .templates import render_lines


def law_counts(rows: list[Mapping[str, str]], law: str) -> tuple[int, int, int, int]:
    """(cases, successes, diverged, failed to run: error, crashed or timed out) of ``law`` among the rows of a
    cases.csv."""
    mine = [r for r in rows if r["law"] == law]
    return (len(mine), sum(r["success"] == "true" for r in mine), sum(r["outcome"] == "diverged" for r in mine),
            sum(r["outcome"] in ("error", "crashed", "timed out") for r in mine))


def lock_lines(rows: list[Mapping[str, str]], laws: list[str]) -> list[str]:
    """The summary's lines on locked actuators: success over the cases whose locks can all be held in level flight
    (the feasible ones, metrics.py) and over those with a level trim at each lock (``trim_exists``), and the
    monitor's detection, isolation and release times and false isolations; nothing when no case has the
    columns."""
    if not any(r.get("feasible") for r in rows):
        return []
    note = _residual_note(rows, laws)
    if not any(r.get(f"lock.{a}.onset") for r in rows for a in ("fin", "cavitator")):
        return render_lines("campaign_no_locks.md",
                            {"false_isolations": ", ".join(f"{law} {_false_isolations(rows, law)}" for law in laws),
                             "false_alarms": ", ".join(f"{law} {_false_alarms(rows, law)}" for law in laws),
                             "residual_note": note})
    feasible = [r for r in rows if r.get("feasible") == "true"]
    with_trim = [r for r in rows if r.get("trim_exists") == "true"]
    return render_lines("campaign_locks.md", {"feasible_rates": "\n".join(_rate_rows(feasible, laws, errors=False)),
                                              "trim_rates": "\n".join(_rate_rows(with_trim, laws, errors=False)),
                                              "monitor_rows": "\n".join(_monitor_rows(rows, laws)),
                                              "residual_note": note})


def _false_isolations(rows: list[Mapping[str, str]], law: str) -> int:
    """How many times ftc_active's monitor isolated an actuator that was not locked, over ``law``'s cases."""
    return sum(int(float(r.get("false_isolations") or 0)) for r in rows if r["law"] == law)


def _false_alarms(rows: list[Mapping[str, str]], law: str) -> int | str:
    """How many times ftc_active's test fired on a servo without a fault, over ``law``'s cases ("-" for a table
    made before they were counted)."""
    if not any("false_alarms" in r for r in rows):
        return "-"
    return sum(int(float(r.get("false_alarms") or 0)) for r in rows if r["law"] == law)


def _residual_note(rows: list[Mapping[str, str]], laws: list[str]) -> str:
    """Over how many of each law's cases the monitor's residual was ever nonzero: where it never was (ideal
    servos reporting exactly), no alarm is no evidence."""
    if not any("residual_nonzero" in r for r in rows):
        return "(This table was made before the monitor's residual was recorded per case.)"
    counts = []
    for law in laws:
        mine = [r for r in rows if r["law"] == law]
        counts.append(f"{law} {sum(r.get('residual_nonzero') == 'true' for r in mine)} of {len(mine)}")
    return ("Cases whose monitor residual was ever nonzero (only there do no false alarms count as evidence): "
            + ", ".join(counts) + ".")


def _monitor_rows(rows: list[Mapping[str, str]], laws: list[str]) -> list[str]:
    """A row per law and locked actuator: locks, detections and isolations with their median and max times
    after the onset, releases of the locks that ended, and the law's false isolations."""
    lines = []
    for law in laws:
        lr = [r for r in rows if r["law"] == law]
        false = _false_isolations(rows, law)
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
                         f"{false} | {_false_alarms(rows, law)} |")
    return lines


def summarise(out: str | Path, campaign: Campaign | None = None) -> Path:
    """DIR/summary.md and its plots from DIR/cases.csv (the campaign: ``campaign``, else the one
    DIR/campaign.json names)."""
    out = Path(out)
    if campaign is None:
        campaign = recorded_campaign(out)
    with open(out / "cases.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    # the sweep's cases (one key set, none of the grid's) are summarised on their own, after the rest
    swept = [r for r in rows if any(r.get(k) for k in campaign.sweep)]
    rows = [r for r in rows if r not in swept]
    laws = list(campaign.runs)
    lines = _summary_head(campaign, rows, swept, laws) + lock_lines(rows, laws)
    metric = campaign.success[0].column if campaign.success else "iae.z"
    dims = [k for k, v in campaign.grid.items() if len(v) > 1]  # the grid's dimensions
    if len(dims) == 2 and not campaign.distributions and not campaign.also:
        lines += _heatmap(out, campaign, rows, laws, metric, dims)
    else:
        lines += _cdf_plot(out, rows, laws, metric)
    lines += _sweep_lines(campaign, swept, laws, metric)
    (out / "summary.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return out / "summary.md"


def _summary_head(campaign: Campaign, rows: list[dict], swept: list[dict], laws: list[str]) -> list[str]:
    """The summary's title, description, success rule and table of successes per law."""
    success = ", ".join(f"{b.column} {'<= ' + format(b.below, 'g') if b.below is not None else ''}"
                        f"{' >= ' + format(b.above, 'g') if b.above is not None else ''}" for b in campaign.success)
    return render_lines("campaign_summary.md", {
        "name": campaign.path.stem, "description": campaign.description, "scenario": campaign.scenario_source,
        "cases": str(len(rows) // max(1, len(laws))),
        "swept": f" (and {len(swept) // max(1, len(laws))} of the sweep, below)" if swept else "",
        "laws": ", ".join(laws), "success": success or "nothing else",
        "rates": "\n".join(_rate_rows(rows, laws, errors=True))})


def _rate_rows(rows: list[Mapping[str, str]], laws: list[str], errors: bool) -> list[str]:
    """A table row per law: cases, successes, rate, its Wilson interval, divergences (and errors)."""
    out = []
    for law in laws:
        n, ok, diverged, failed = law_counts(rows, law)
        lo, hi = wilson(ok, n)
        out.append(f"| {law} | {n} | {ok} | {ok / max(1, n):.3f} | {lo:.3f}-{hi:.3f} | {diverged} |"
                   + (f" {failed} |" if errors else ""))
    return out


def _value(r: dict, key: str) -> float:
    """A case's value of column ``key``, NaN when it has none."""
    try:
        return float(r[key])
    except (KeyError, ValueError):
        return math.nan


def _heatmap(out: Path, campaign: Campaign, rows: list[dict], laws: list[str], metric: str,
             dims: list[str]) -> list[str]:
    """DIR/heatmap.png of a two-dimensional grid: ``metric`` per law over the grid; its summary lines."""
    import numpy as np
    plt = pyplot()
    kx, ky = dims
    xs, ys = campaign.grid[kx], campaign.grid[ky]
    fig, axes = plt.subplots(1, len(laws), figsize=(5.5 * len(laws), 4.2), squeeze=False)
    for ax, law in zip(axes[0], laws):
        grid = np.full((len(ys), len(xs)), np.nan)
        good = np.zeros_like(grid, dtype=bool)
        for r in (r for r in rows if r["law"] == law):
            i, j = ys.index(type(ys[0])(float(r[ky]))), xs.index(type(xs[0])(float(r[kx])))
            grid[i, j] = _value(r, metric)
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
    return render_lines("campaign_heatmap.md", {})


def _cdf_plot(out: Path, rows: list[dict], laws: list[str], metric: str) -> list[str]:
    """DIR/cdf.png: the empirical CDFs of the recovery time and of ``metric`` per law; its summary lines."""
    import numpy as np
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for law in laws:
        lr = [r for r in rows if r["law"] == law]
        for ax, key in zip(axes, ("recovery_time.z", metric)):
            # of the runs that stayed in the envelope; a fraction of all the law's cases
            v = np.sort([x for x in (_value(r, key) for r in lr if r["outcome"] == "ok") if math.isfinite(x)])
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
    return render_lines("campaign_cdf.md", {})


def _sweep_lines(campaign: Campaign, swept: list[dict], laws: list[str], metric: str) -> list[str]:
    """A table per swept key: success (o), failure (x) or divergence (d) and ``metric`` per law."""
    lines = []
    for key in campaign.sweep:
        fixed = ", ".join(f"{k} = {toml_literal(v)}" for k, v in campaign.sweep_with.items())
        rows = []
        for v in campaign.sweep[key]:
            cells = []
            for law in laws:
                r = next((r for r in swept if r["law"] == law and r.get(key) and float(r[key]) == float(v)), None)
                if r is None:
                    cells.append("")
                else:
                    mark = "o" if r["success"] == "true" else ("d" if r["outcome"] == "diverged" else "x")
                    cells.append(f"{mark} {_value(r, metric):.3g}")
            rows.append((f"| {v:g} | " if isinstance(v, float) else f"| {v} | ") + " | ".join(cells) + " |")
        lines += render_lines("campaign_sweep.md", {
            "key": key, "fixed": ", with " + fixed if fixed else "", "metric": metric,
            "header": "| " + key + " | " + " | ".join(laws) + " |", "separator": "|---" * (1 + len(laws)) + "|",
            "rows": "\n".join(rows)})
    return lines
