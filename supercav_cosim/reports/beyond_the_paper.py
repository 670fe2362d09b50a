"""docs/BEYOND.md: the three laws under actuator limits, with the figures, the tuning and the robustness results, and
what sensor faults do to each law (the command is ``python -m supercav_cosim.beyond``).

:func:`write_beyond` runs (monolithic engine; the co-simulation gives the same numbers, tests/test_cosim.py) the
scenario ``limits_step_faults`` with its three laws, the cliffs of the hand-retuned paper FTC, the robustness check of
``ftc_constrained`` and of the retuned FTC (each gain -50 % and +50 %), and the paper's scenarios without
actuator limits; reads the limits fault-grid campaign's ``cases.csv`` (``--campaign``, default
``docs/campaigns/limits_fault_grid``, made by ``python -m supercav_cosim.campaign
scenarios/campaigns/limits_fault_grid.toml --out docs/campaigns/limits_fault_grid --engine monolithic``; the
sensor-fault campaign's beside it, ``sensor_grid``), runs ``sensor_faults`` and its two sensor faults alone, and
the tuning's candidates (``docs/beyond/tuning_ftc_constrained.csv``, made by ``python -m
supercav_cosim.tuning --out ...``), and the section on realistic sensors (:mod:`.realistic_sensors`, the
noise_monte_carlo campaign's results beside the others).  It writes ``BEYOND.md`` and its figures into a folder.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..analysis.gain_search import (
    ACTIVE_ROBUSTNESS,
    LOCK_CASE,
    ROBUSTNESS_GAINS,
    SCENARIO_BOUND,
    TUNING_CASES,
    case_error,
    robustness,
)
from ..analysis.metrics import command_quality, tracking_errors, window_max
from ..loop.scenario import load_scenario
from ..loop.simulation import Diverged, simulate
from .campaign_findings import (
    LAW_NAME,
    LAWS,
    LIMITS_LAWS,
    campaign_lines,
    campaign_rows,
    failed_cases,
    lock_breakdown,
    mixed_breakdown,
    sensor_campaign_rows,
    sensor_grid_findings,
    tuning_rows,
)
from .figures import pyplot, scenario_figure
from .realistic_sensors import realistic_values
from .realistic_servo import servo_values
from .templates import render_template

LIMITS_SCENARIO = "limits_step_faults"
SENSOR_SCENARIO = "sensor_faults"
#: the hand-retuned paper FTC's neighbours that lose the vehicle (the issue's cliffs)
CLIFFS = [["kappa2_1=6.0", "kappa2_2=6.0"],
          ["kappa1_1=4.0", "kappa1_2=4.0", "kappa2_1=8.0", "kappa2_2=8.0"],
          ["lambda=100.0"]]
PAPER_FAULT_SCENARIOS = ("paper_step_faults", "paper_tracking_faults")


def _run(scenario, law):
    """(trajectory, diverged_at or None)."""
    try:
        return simulate(scenario, law, "monolithic"), None
    except Diverged as d:
        return d.trajectory, d.time


def _fmt(err: float) -> str:
    return "left the envelope" if err == math.inf else f"{err:.2e} m"


def limits_table(out: Path) -> tuple[list[str], dict[str, float], dict]:
    """The laws on limits_step_faults: a table row each, max |e_z| over 8-20 s by law and the runs; the two
    figures."""
    s = load_scenario(LIMITS_SCENARIO)
    runs, rows, errors = {}, [], {}
    for law in LIMITS_LAWS:
        tr, div = _run(s, law)
        runs[law] = tr
        err = window_max(tr.time, tracking_errors(tr, s, law)["z"], SCENARIO_BOUND[0], s.stop) if div is None \
            else math.inf
        errors[law] = err
        h = np.diff(tr.time)
        rates = [np.max(np.abs(np.diff(tr[f"controller.delta_{c}_cmd"])[:-1] / h[:-1])) for c in "fc"]
        # what the actuator block's own saturation/rate limit removed: applied - (g * command + d)
        cut = max(float(np.max(np.abs(tr[f"faults.delta_{c}"] - (tr[f"faults.g_{c}"] * tr[f"controller.delta_{c}_cmd"]
                                                                  + tr[f"faults.d_{c}"])))) for c in "fc")
        rows.append(f"| {LAW_NAME[law]} | {'ok' if div is None else f'left the envelope at {div:.3g} s'} | "
                    f"{_fmt(err) if div is None else '-'} | "
                    f"{np.degrees(np.max(np.abs(tr['controller.delta_f_cmd']))):.1f} / "
                    f"{np.degrees(np.max(np.abs(tr['controller.delta_c_cmd']))):.1f} | "
                    f"{np.degrees(rates[0]):.0f} / {np.degrees(rates[1]):.0f} | {np.degrees(cut):.3g} |")
    scenario_figure(out / "beyond" / "limits_step_faults.png", s, runs)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 3.6))
    for law, tr in runs.items():
        ax.semilogy(tr.time, np.abs(tracking_errors(tr, s, law)["z"]) + 1e-9, lw=0.8, label=LAW_NAME[law])
    ax.axhline(0.005, color="k", lw=0.6, ls="--", label="0.005 m")
    ax.axhline(5e-4, color="grey", lw=0.6, ls=":", label="paper's claim 5e-4 m")
    ax.axvline(5.0, color="grey", lw=0.6, ls=":")
    ax.set_ylim(1e-6, 10)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|z - z_d| [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title("limits_step_faults: depth error of each law (fin +-25 deg, cavitator +-15 deg, 200 deg/s)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "beyond" / "limits_depth_error.png", dpi=90)
    plt.close(fig)
    return rows, errors, runs


def transient_rows(runs: dict) -> list[str]:
    """The fin command's transient quality over the step's first 2 s and the depth error over 8-20 s on
    limits_step_faults: each law, and ftc_constrained without its prefilter (as it was before it)."""
    s = load_scenario(LIMITS_SCENARIO)
    fin = s.config("faults").fin
    without = load_scenario(LIMITS_SCENARIO, ["controller.ftc_constrained.prefilter_bandwidth=inf"])
    cases = [(LAW_NAME[law], runs[law], s, law) for law in LIMITS_LAWS]
    cases.insert(2, ("ftc_constrained without the prefilter", _run(without, "ftc_constrained")[0], without,
                     "ftc_constrained"))
    rows = []
    for name, tr, sc, law in cases:
        q = command_quality(tr.time, tr["controller.delta_f_cmd"], fin.u_max, fin.rate, 0.0, 2.0)
        err = window_max(tr.time, tracking_errors(tr, sc, law)["z"], SCENARIO_BOUND[0], sc.stop)
        rows.append(f"| {name} | {q['total_variation']:.3f} | {q['time_at_rate_limit']:.3f} | "
                    f"{q['time_at_magnitude_limit']:.3f} | {err:.4f} |")
    return rows


def active_robustness_rows() -> tuple[list[str], bool]:
    """ftc_active: each gain, threshold and weight -50 % / +50 %, on limits_step_faults and on the lock case."""
    plain = {(n, f): e for n, f, e in robustness(LIMITS_SCENARIO, "ftc_active", names=ACTIVE_ROBUSTNESS)}
    lock = {(n, f): e for n, f, e in robustness(LIMITS_SCENARIO, "ftc_active", names=ACTIVE_ROBUSTNESS,
                                                 overrides=LOCK_CASE)}
    keys = sorted(plain, key=lambda k: (ACTIVE_ROBUSTNESS.index(k[0]), k[1]))
    rows = [f"| {n} x {f:g} | {_fmt(plain[(n, f)])} | {_fmt(lock[(n, f)])} |" for n, f in keys]
    return rows, all(e < math.inf for e in [*plain.values(), *lock.values()])


def cliff_rows(baseline_error: float) -> list[str]:
    """The baseline's gains changed as in :data:`CLIFFS`, for the paper FTC and for ftc_constrained given the
    same (changed) baseline gains in place of its own; ``baseline_error`` is the paper FTC's, unchanged."""
    s = load_scenario(LIMITS_SCENARIO)
    as_baseline = [f"controller.ftc_constrained.{k}={s.controller_values[k]!r}"
                   for k in s.law_values["ftc_constrained"]]
    rows = []
    for sets in CLIFFS:
        paper = case_error(LIMITS_SCENARIO, "ftc", [f"controller.ftc.{x}" for x in sets], SCENARIO_BOUND[0])
        mine = case_error(LIMITS_SCENARIO, "ftc_constrained",
                          as_baseline + [f"controller.ftc_constrained.{x}" for x in sets], SCENARIO_BOUND[0])
        rows.append(f"| {', '.join(sets)} | {_fmt(paper)} | {_fmt(mine)} |")
    unchanged = case_error(LIMITS_SCENARIO, "ftc_constrained", as_baseline, SCENARIO_BOUND[0])
    return [f"| (none: the baseline's gains) | {_fmt(baseline_error)} | "
            f"{_fmt(unchanged)} |"] + rows


def robustness_rows() -> tuple[list[str], bool, int]:
    """Each gain -50 % / +50 % on the scenario: the retuned paper FTC beside ftc_constrained."""
    mine = {(n, f): e for n, f, e in robustness(LIMITS_SCENARIO, "ftc_constrained")}
    base = {(n, f): e for n, f, e in robustness(LIMITS_SCENARIO, "ftc")}
    keys = sorted(set(mine) | set(base), key=lambda k: (ROBUSTNESS_GAINS.index(k[0]), k[1]))
    rows = [f"| {n} x {f:g} | {_fmt(base[(n, f)]) if (n, f) in base else '-'} | "
            f"{_fmt(mine[(n, f)]) if (n, f) in mine else '-'} |" for n, f in keys]
    return rows, all(e < math.inf for e in mine.values()), sum(e == math.inf for e in base.values())


def paper_rows() -> list[str]:
    """The paper's scenarios (no actuator limits): ftc with the paper's gains; ftc_constrained with its tuned gains
    and the limits of limits_step_faults as its own design limits; and with no limits at all."""
    tuned = load_scenario(LIMITS_SCENARIO)
    gains = tuned.law_values["ftc_constrained"]
    design = {k: v for k, v in tuned.controller_values.items() if k.startswith("limits.")}
    rows = []
    for name in PAPER_FAULT_SCENARIOS:
        path = name
        base = [f"controller.ftc_constrained.{k}={v!r}" for k, v in gains.items()]
        s0 = load_scenario(path)
        onset = s0.fault_onset
        errs = [case_error(path, "ftc", [], onset),
                case_error(path, "ftc_constrained", base + [f"controller.{k}={v!r}" for k, v in design.items()], onset),
                case_error(path, "ftc_constrained", base, onset)]
        rows.append(f"| {name} | {_fmt(errs[0])} | {_fmt(errs[1])} ({errs[1] / errs[0]:.2f} x) | {_fmt(errs[2])} |")
    return rows


def paper_false_isolations() -> str:
    """ftc_active on the paper's three scenarios, with its tuned gains and the limits of limits_step_faults as its
    design limits (as for ftc_constrained above): how often its monitor isolated an actuator (none is locked)."""
    tuned = load_scenario(LIMITS_SCENARIO)
    sets = [f"controller.ftc_active.{k}={v!r}" for k, v in tuned.law_values["ftc_constrained"].items()]
    sets += [f"controller.{k}={v!r}" for k, v in tuned.controller_values.items() if k.startswith("limits.")]
    counts = []
    for name in ("paper_step_nominal",) + PAPER_FAULT_SCENARIOS:
        s = load_scenario(name, sets + ['simulation.laws=["ftc_active"]'])
        tr, _ = _run(s, "ftc_active")
        flags = np.stack([tr["controller.fin_locked"], tr["controller.cavitator_locked"]]) > 0.5
        counts.append(f"{name} {int(np.sum(flags[:, 1:] & ~flags[:, :-1]) + np.sum(flags[:, 0]))}")
    return ("Isolations by ftc_active's monitor on the paper's scenarios (no actuator is locked; the tuned gains "
            "with the limits of `limits_step_faults` as design limits): " + ", ".join(counts) + ".")


def other_scenario_rows(name: str = "mismatch_stuck_fin") -> list[str]:
    """Every law of another shipped scenario with limits: outcome and max |z - z_d| over 8 s to the end."""
    s = load_scenario(name)
    return [f"| {LAW_NAME[law]} | {_fmt(case_error(name, law, [], 8.0))} |" for law in s.laws]


def trim_lines(out: Path) -> list[str]:
    """The feasibility map of level flight with a locked actuator on limits_step_faults (python -m
    supercav_cosim.trim): its ranges, a table every 5 deg, the figure."""
    from ..analysis.feasibility import TABLE_HEAD, feasibility_map, feasible_ranges, plot_map, table_rows
    s = load_scenario(LIMITS_SCENARIO)
    fmap = feasibility_map(s, 1.0)
    plot_map(fmap, s, out / "beyond" / "trim_feasibility.png")
    ranges = {locked: ", ".join(f"{math.degrees(a):g} to {math.degrees(b):g} deg" for a, b in feasible_ranges(pts))
              or "none" for locked, pts in fmap.items()}
    return [
        f"With the fin locked, a level trim exists for lock angles {ranges['fin']}; with the cavitator "
        f"locked, for {ranges['cavitator']} (1 deg steps over each actuator's range, the other within its "
        "limit; whether the flight a lock finds can reach it, and the other actuator's own faults, are the "
        "campaigns' feasibility below). The table every 5 deg:",
        "",
        *TABLE_HEAD,
        *table_rows(fmap, s, 5.0),
        "",
        "![trim feasibility](beyond/trim_feasibility.png)",
    ]


def sensor_rows() -> tuple[list[str], dict]:
    """The three laws on sensor_faults, and with each of its two sensor faults alone: a table row each (outcome,
    the true and the measured depth at the end, max |z - z_d| of the true and of the measured depth over
    12-20 s, rho_hat_1 at the end), and those numbers by (faults, law)."""
    rows, found = [], {}
    for label, sets in (("both", []), ("depth bias alone", ["sensors.theta.noise.enabled=false"]),
                        ("pitch noise alone", ["sensors.z.bias.enabled=false"])):
        s = load_scenario(SENSOR_SCENARIO, sets)
        for law in LAWS:
            tr, div = _run(s, law)
            t, z_d = tr.time, tr["controller.z_d"]
            true_err = window_max(t, tr["plant.z"] - z_d, 12.0, s.stop)
            meas_err = window_max(t, tr["sensors.z_meas"] - z_d, 12.0, s.stop)
            outcome = "ok" if div is None else f"left the envelope at {div:.2f} s"
            end = (f"{tr['plant.z'][-1]:.4f} | {tr['sensors.z_meas'][-2]:.4f} | {true_err:.4f} | {meas_err:.4f}"
                   if div is None else " | | |")
            rows.append(f"| {label} | {LAW_NAME[law]} | {outcome} | {end} | {tr['controller.rho_hat_1'][-1]:.3g} |")
            found[label, law] = {"true": true_err, "measured": meas_err, "diverged": div,
                                 "rho_hat_1": float(tr["controller.rho_hat_1"][-1])}
    return rows, found


def sensor_findings(found: dict) -> list[str]:
    """What the sensor_faults runs show, with their numbers."""
    bias = {law: found["depth bias alone", law] for law in LAWS}
    noise = {law: found["pitch noise alone", law] for law in LAWS}
    rho0 = load_scenario(SENSOR_SCENARIO).controller("ftc").gains.rho_hat0[0]

    def err(r):
        return "leaves the envelope" if r["diverged"] is not None else f"{r['true']:.3g} m"
    return [
        "With the depth bias alone, each law drives the measured depth to the reference (max |measured z - z_d| "
        "over 12-20 s: " + ", ".join(f"{bias[law]['measured']:.2g} m" for law in LAWS) + ") and so the true depth to "
        "0.1 m from it (" + ", ".join(f"{bias[law]['true']:.3g} m" for law in LAWS) + f", for {', '.join(LAWS)}). None "
        "of them can tell a biased depth sensor from a true offset, and no law that sees only the biased "
        "measurement can: the bias is not observable from the depth alone. Telling them apart needs another "
        "measurement of depth or a model of the sensor, which is fault detection, not the paper's fault "
        "tolerance.",
        "",
        f"With the pitch noise alone (0.05 deg), conventional backstepping, which adapts nothing, tracks within "
        f"{err(noise['backstepping'])}. The paper's FTC's estimate rho_hat_1 grows from {rho0:g} to "
        f"{noise['ftc']['rho_hat_1']:.3g} in 20 s (its error {err(noise['ftc'])}), and ftc_constrained's to "
        f"{noise['ftc_constrained']['rho_hat_1']:.3g}, its error {err(noise['ftc_constrained'])}. The update law "
        "(32) integrates lambda |v2| against a leakage epsilon(t) that decays to zero; noise keeps |v2| away "
        "from zero, so rho_hat grows without bound (the parameter drift of adaptive laws without a dead zone or "
        "a lasting leakage; Ioannou and Sun, Robust Adaptive Control, 1996), the faster the larger lambda (738 "
        "for the tuned ftc_constrained, 30 for the retuned FTC). The sweep below gives the noise level at which "
        "each law fails. These results hold for this step scenario, these gains and these two faults.",
    ]


def _verdict(law: str, ok: bool, loses: str) -> str:
    """The robustness check's sentence for ``law``: every perturbation kept the vehicle, or not."""
    return f"`{law}` " + ("keeps the vehicle in the envelope under every one of them" if ok
                          else f"LOSES THE VEHICLE under at least {loses}")


def _paper_note(paper: list[str]) -> str:
    """What the tuned gains do on the paper's scenarios with no limit at all (the rows of :func:`paper_rows`)."""
    if any("left the envelope" in row for row in paper):
        first = ("Gains tuned for limits are high gains: with no limit at all their first command can be many "
                 "radians, and the vehicle may leave the envelope within the first steps (a row above that says so). ")
    else:
        first = ("With the reference prefilter the tuned gains start from the vehicle's own state, so even with no "
                 "limit at all their first commands stay small and they hold the paper's scenarios. ")
    return first + "A controller tuned for limited actuators is meant to be given its limits; they are its parameters."


def write_beyond(out: Path, campaign: Path) -> Path:
    """Run everything and write ``out/BEYOND.md`` (module docstring) from the template
    ``templates/BEYOND.md``: the prose there, the numbers and tables from the functions above."""
    (out / "beyond").mkdir(parents=True, exist_ok=True)
    table, errors, runs = limits_table(out)
    active_robust, active_robust_ok = active_robustness_rows()
    robust, robust_ok, baseline_lost = robustness_rows()
    paper = paper_rows()
    tuned = load_scenario(LIMITS_SCENARIO).law_values["ftc_constrained"]
    sensor_counts, sensor_sweep = sensor_campaign_rows(campaign.parent / "sensor_grid")
    sensor_table, sensor_found = sensor_rows()
    heatmap = Path("campaigns") / campaign.name / "heatmap.png"
    rows = dict(
        limits_table=table, cliffs=cliff_rows(errors["ftc"]),
        tuned_gains=[f"    {k} = {v!r}" for k, v in tuned.items()],
        tuning_rows=tuning_rows(out / "beyond" / "tuning_ftc_constrained.csv"), robust=robust,
        fault_grid_rates=campaign_rows(campaign), failed_cases=[f"- {c}" for c in failed_cases(campaign)] or ["none."],
        monte_carlo_rates=campaign_rows(campaign.parent / "limits_monte_carlo"), other_scenario=other_scenario_rows(),
        paper=paper, trims=trim_lines(out), transient=transient_rows(runs),
        lock_rates=campaign_lines(campaign.parent / "lock_in_place"),
        lock_breakdown=lock_breakdown(campaign.parent / "lock_in_place"),
        mixed_rates=campaign_lines(campaign.parent / "mixed_monte_carlo"),
        mixed_breakdown=mixed_breakdown(campaign.parent / "mixed_monte_carlo"), active_robust=active_robust,
        sensor_table=sensor_table, sensor_findings=sensor_findings(sensor_found), sensor_counts=sensor_counts,
        sensor_grid_findings=sensor_grid_findings(campaign.parent / "sensor_grid"), sensor_sweep=sensor_sweep)
    values = {name: "\n".join(lines) for name, lines in rows.items()}
    values.update(
        tuning_cases=str(len(TUNING_CASES)),
        robust_verdict=_verdict("ftc_constrained", robust_ok, "one")
        + f"; the retuned paper FTC loses it under {baseline_lost} of them.",
        heatmap=f"![heatmap]({heatmap})" if (campaign / "heatmap.png").is_file() else "",
        paper_note=_paper_note(paper), paper_isolations=paper_false_isolations(),
        active_verdict=_verdict("ftc_active", active_robust_ok, "one of them") + ".",
        noise_header="| pitch noise std [rad] | " + " | ".join(LAW_NAME[law] for law in LAWS) + " |")
    path = out / "BEYOND.md"
    path.write_text(render_template("BEYOND.md", values)
                    + render_template("BEYOND_realistic.md", realistic_values(out, campaign.parent))
                    + render_template("BEYOND_servo.md", servo_values(campaign.parent)), encoding="utf-8")
    return path
