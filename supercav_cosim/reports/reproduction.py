"""The paper's figures and a claim-by-claim reproduction report (the command is ``python -m
supercav_cosim.report``).

:func:`run_paper` runs the paper's three scenarios (both laws); :func:`write_figures` writes the figures of Section 4
(Figs 5-24; the FTC and the conventional law side by side where the paper compares them) as PNG, and
:func:`write_report` ``REPRODUCTION.md``, which puts each claim of the paper beside the number measured here.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..analysis.metrics import law_metrics, tracking_errors
from ..cosim.trajectory import Trajectory
from ..loop.scenario import Scenario, load_scenario
from ..loop.simulation import simulate
from .figures import SIGNALS, pyplot
from .templates import render_template

PAPER_SCENARIOS = ("paper_step_nominal", "paper_step_faults", "paper_tracking_faults")
LAW_TITLE = {"ftc": "proposed adaptive FTC (31)", "backstepping": "compared backstepping (25)",
             "ftc_constrained": "constrained FTC (beyond the paper, docs/BEYOND.md)"}
def run_paper(engine: str) -> dict[str, tuple[Scenario, dict[str, Trajectory]]]:
    """Each paper scenario with all its laws, through ``engine``."""
    out = {}
    for name in PAPER_SCENARIOS:
        s = load_scenario(name)
        out[name] = (s, {law: simulate(s, law, engine) for law in s.laws})
    return out


# ---------------------------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------------------------
def _tracking_figure(path: Path, title: str, runs: dict[str, Trajectory], signal: str, laws: list[str],
                     onset: float | None) -> None:
    plt = pyplot()
    col, ref, label, k = SIGNALS[signal]
    fig, axes = plt.subplots(1, len(laws), figsize=(6 * len(laws), 3.6), squeeze=False, sharey=True)
    for ax, law in zip(axes[0], laws):
        tr = runs[law]
        ax.plot(tr.time, k * tr[ref], "r--", lw=1.2, label="desired")
        ax.plot(tr.time, k * tr[col], "b-", lw=1.0, label="actual")
        if onset is not None:
            ax.axvline(onset, color="grey", lw=0.8, ls=":", label="fault onset")
        ax.set_title(LAW_TITLE[law], fontsize=10)
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(label)
    axes[0][0].legend(fontsize=8)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _control_figure(path: Path, title: str, runs: dict[str, Trajectory], laws: list[str]) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(1, len(laws), figsize=(6 * len(laws), 3.6), squeeze=False)
    for ax, law in zip(axes[0], laws):
        tr = runs[law]
        for c, lab in (("faults.delta_f", "delta_f (at the fin)"), ("faults.delta_c", "delta_c (at the cavitator)")):
            ax.plot(tr.time, np.degrees(tr[c]), lw=1.0, label=lab)
        ax.set_title(LAW_TITLE[law], fontsize=10)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("deflection [deg]")
        ax.set_ylim(-15, 15)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title + " (first samples, up to 114 deg, clipped)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _adaptive_figure(path: Path, tr: Trajectory) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.6))
    axes[0].plot(tr.time, tr["controller.epsilon"], lw=1.0)
    axes[0].set_title("Fig 19: adaptive gain epsilon(t)", fontsize=10)
    axes[1].plot(tr.time, tr["controller.rho_hat_1"], lw=1.0, label="rho_hat_1")
    axes[1].plot(tr.time, tr["controller.rho_hat_2"], lw=1.0, label="rho_hat_2")
    axes[1].set_title("Fig 20: adaptive parameters rho_hat", fontsize=10)
    axes[1].legend(fontsize=8)
    for ax in axes:
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_figures(out: Path, results) -> list[str]:
    """The PNGs; returns their file names in figure order."""
    out.mkdir(parents=True, exist_ok=True)
    names = []

    def fig(name, fn, *args):
        fn(out / name, *args)
        names.append(name)

    s, runs = results["paper_step_nominal"]
    both = list(runs)
    fig("fig05_06_position_nominal.png", _tracking_figure, "Figs 5-6: position tracking, no faults", runs, "z", both,
        None)
    fig("fig07_08_angle_nominal.png", _tracking_figure, "Figs 7-8: angle tracking, no faults", runs, "theta", both,
        None)
    s, runs = results["paper_step_faults"]
    onset = s.fault_onset
    for figs, sig, what in (("09_10", "z", "position"), ("11_12", "theta", "angle"), ("13_14", "w", "velocity"),
                            ("15_16", "q", "angular velocity")):
        fig(f"fig{figs}_{sig}_faults.png", _tracking_figure, f"Figs {figs.replace('_', '-')}: {what} tracking with "
            f"the faults (41)-(42) from {onset:g} s", runs, sig, list(runs), onset)
    fig("fig17_18_control_faults.png", _control_figure, "Figs 17-18: control deflections with faults", runs,
        list(runs))
    fig("fig19_20_adaptive_faults.png", _adaptive_figure, runs["ftc"])
    s, runs = results["paper_tracking_faults"]
    for n, sig, what in (("21", "z", "position"), ("22", "theta", "angle"), ("23", "w", "velocity"),
                         ("24", "q", "angular velocity")):
        fig(f"fig{n}_{sig}_tracking.png", _tracking_figure, f"Fig {n}: {what} tracking of continuous signals (43), "
            f"faults from {onset:g} s", runs, sig, ["ftc"], onset)
    return names


# ---------------------------------------------------------------------------------------------
# The claims
# ---------------------------------------------------------------------------------------------
def _max_after(traj, s, law, signal, t0, t1=None):
    e = tracking_errors(traj, s, law)[signal]
    t = traj.time
    sel = (t >= t0) & (t <= (t1 if t1 is not None else t[-1]))
    return float(np.max(np.abs(e[sel])))


def _fmt(x, unit=""):
    if x is None:
        return "never (within the run)"
    return f"{x:.3g}{(' ' + unit) if unit else ''}"


def claims(results) -> list[tuple[str, str, str, str]]:
    """(figure, the paper's claim, what is measured here, verdict)."""
    rows = []
    s, runs = results["paper_step_nominal"]
    for law in runs:
        m = law_metrics(runs[law], s, law)
        ez = _max_after(runs[law], s, law, "z", 5.0)
        eth = _max_after(runs[law], s, law, "theta", 5.0)
        ok = ez < 5e-3 and eth < 1e-3
        rows.append(("5-8", f"without faults the {law} law tracks the desired position and angle accurately",
                     f"max abs(e_z) over [5, 20] s = {_fmt(ez, 'm')}, "
                     f"max abs(e_theta) = {_fmt(math.degrees(eth), 'deg')}; "
                     f"final e_z = {_fmt(m['final_error']['z'], 'm')}",
                     "reproduced" if ok else "not reproduced"))
    s, runs = results["paper_step_faults"]
    onset = s.fault_onset
    ftc, bs = (law_metrics(runs[law], s, law) for law in ("ftc", "backstepping"))
    ez_ftc = _max_after(runs["ftc"], s, "ftc", "z", onset + 3.0)
    ez_bs = _max_after(runs["backstepping"], s, "backstepping", "z", onset + 3.0)
    rows.append(("9", "with the faults the FTC's position error is below 5e-4 m from about 8 s",
                 f"max abs(e_z) over [8, 20] s = {_fmt(ez_ftc, 'm')}",
                 "reproduced" if ez_ftc < 5e-4 else f"not reproduced ({ez_ftc / 5e-4:.0f} x the claim)"))
    rows.append(("9-16", "the conventional law does not track after the fault; the FTC tracks better",
                 f"max abs(e_z) over [8, 20] s: FTC {_fmt(ez_ftc, 'm')}, backstepping {_fmt(ez_bs, 'm')}; "
                 f"IAE(z): FTC {_fmt(ftc['iae']['z'], 'm s')}, backstepping {_fmt(bs['iae']['z'], 'm s')}",
                 "reproduced" if ez_ftc < ez_bs and ftc["iae"]["z"] < bs["iae"]["z"] else "not reproduced"))
    tol = s.metrics.tolerance
    rec = ftc["recovery_time"]
    within = [sig for sig in ("theta", "w", "q") if rec[sig] is not None and rec[sig] <= 1.5]
    rows.append(("11, 13, 15", "the FTC's angle, velocity and rate errors converge to zero again about 1 s after "
                 "the fault", "time after the onset from which the error stays within "
                 + ", ".join(f"{sig}: {_fmt(tol[sig])} -> {_fmt(rec[sig], 's')}" for sig in ("theta", "w", "q")),
                 "reproduced" if len(within) == 3 else f"not reproduced ({3 - len(within)} of 3 signals later)"))
    tr = runs["ftc"]
    t = tr.time
    before = float(tr["controller.rho_hat_1"][np.searchsorted(t, onset) - 1])
    end = float(tr["controller.rho_hat_1"][-1])
    epsilon = tr["controller.epsilon"]
    rows.append(("19", "the adaptive gain epsilon decays (epsilon' = -gamma epsilon)",
                 f"epsilon(0) = {epsilon[0]:g}, epsilon(5 s) = {_fmt(epsilon[np.searchsorted(t, 5.0)])}",
                 "reproduced" if epsilon[-2] < 1e-6 * epsilon[0] else "not reproduced"))
    rows.append(("20", "rho_hat converges towards zero while the system is normal and takes a new value when the "
                 "faults occur", f"rho_hat_1: {tr['controller.rho_hat_1'][0]:g} at 0 s, {before:.3g} just before "
                 f"the onset, {end:.3g} at {t[-1]:g} s",
                 "reproduced" if before < 0.1 * tr["controller.rho_hat_1"][0] and end > 2 * before else "partly"))
    s, runs = results["paper_tracking_faults"]
    m = law_metrics(runs["ftc"], s, "ftc")
    ez = _max_after(runs["ftc"], s, "ftc", "z", 1.0, onset)
    ez_after = _max_after(runs["ftc"], s, "ftc", "z", onset + 3.0)
    rec = m["recovery_time"]
    within = [sig for sig in ("theta", "w", "q") if rec[sig] is not None and rec[sig] <= 1.5]
    rows.append(("21-22", "the FTC tracks the continuous signals (43) well",
                 f"max abs(e_z) over [1, 5] s = {_fmt(ez, 'm')}, "
                 f"over [8, 20] s (after the fault) = {_fmt(ez_after, 'm')}",
                 "reproduced" if ez < 5e-3 else "not reproduced"))
    rows.append(("23-24", "with continuous signals, angle, velocity and rate errors re-converge about 1 s after the "
                 "fault", ", ".join(f"{sig}: {_fmt(rec[sig], 's')}" for sig in ("theta", "w", "q")),
                 "reproduced" if len(within) == 3 else f"not reproduced ({3 - len(within)} of 3 signals later)"))
    return rows


def write_report(out: Path, results, figures: list[str], engine: str) -> Path:
    """``out/REPRODUCTION.md`` from the template ``templates/REPRODUCTION.md``: the claims table, the adaptive
    estimate at the end of the fault run and the figures."""
    ftc = results["paper_step_faults"][1]["ftc"]
    values = {"engine": engine, "claims": "\n".join(f"| {f} | {c} | {m} | {v} |" for f, c, m, v in claims(results)),
              "rho_end": f"{float(ftc['controller.rho_hat_1'][-1]):.2g}", "t_end": f"{float(ftc.time[-1]):g}",
              "figures": "\n".join(f"![{f}]({f})" for f in figures)}
    path = out / "REPRODUCTION.md"
    path.write_text(render_template("REPRODUCTION.md", values), encoding="utf-8")
    return path
