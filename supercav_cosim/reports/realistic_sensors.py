"""docs/BEYOND.md, "Realistic sensors": the constrained laws on the state estimator with the bounded adaptation
(scenario ``realistic_sensors``), in the long run, over a sweep of the noise level, and the noise_monte_carlo
campaign.  Each function returns the section's lines with the numbers it measured (monolithic engine)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis.metrics import command_quality, window_max
from ..loop.scenario import load_scenario
from ..loop.simulation import Diverged, simulate
from .campaign_findings import campaign_lines
from .figures import pyplot

REALISTIC_SCENARIO = "realistic_sensors"
REALISTIC_LAWS = ("ftc_constrained", "ftc_active")
#: the sensor suite's noise keys, scaled together by the sweep (and the pitch bias with them)
NOISE_KEYS = ("sensors.z.noise.std", "sensors.theta.noise.std", "sensors.q.noise.std", "sensors.theta.bias.offset")
NOISE_SCALES = (0.0, 0.5, 1.0, 2.0, 3.0, 4.0)
LONG_STOP = 300.0


def _run(scenario, law):
    try:
        return simulate(scenario, law, "monolithic"), None
    except Diverged as d:
        return d.trajectory, d


def _fin_quality(tr, scenario, law, t0: float, t1: float) -> tuple[float, float]:
    """(rate rms of the fin command over [t0, t1], deg/s; the share of that time at the rate limit)."""
    t, u = tr.time, tr["controller.delta_f_cmd"]
    k = np.nonzero((t[:-1] >= t0 - 1e-12) & (t[1:] <= t1 + 1e-12))[0]
    rate = np.diff(u)[k] / np.diff(t)[k]
    limit = scenario.controller(law).limits.rate[0]
    at = command_quality(t, u, np.inf, limit, t0, t1)["time_at_rate_limit"]
    return float(np.degrees(np.sqrt(np.mean(rate ** 2)))), at / (t1 - t0)


def realistic_rows() -> list[str]:
    """Per law on realistic_sensors: outcome, max |z - z_d| over 12-20 s, the fin command's rate rms and share at
    the rate limit over 2-20 s, rho_hat_1's largest value."""
    s = load_scenario(REALISTIC_SCENARIO)
    rows = []
    for law in REALISTIC_LAWS:
        tr, lost = _run(s, law)
        err = window_max(tr.time, tr["plant.z"] - tr["controller.z_d"], 12.0, s.stop)
        rms, share = _fin_quality(tr, s, law, 2.0, s.stop)
        outcome = "ok" if lost is None else f"lost at {lost.time:.2f} s"
        rows.append(f"| {law} | {outcome} | {err:.4f} | {rms:.1f} | {100 * share:.1f} % | "
                    f"{tr['controller.rho_hat_1'].max():.3g} |")
    return rows


def long_run_rows() -> list[str]:
    """300 s runs: realistic_sensors, limits_step_faults with and without the bounded adaptation (its leakage), both
    scenarios with a depth envelope of 50 m: outcome, max |z - z_d| over the last 20 s, rho_hat_1's
    largest over 100-200 s and 200-300 s and their ratio."""
    cases = (("realistic_sensors", REALISTIC_SCENARIO, []),
             ("limits_step_faults, (32) as printed (no leakage)", "limits_step_faults",
              ["controller.ftc_constrained.adaptation.leakage=0.0"]),
             ("limits_step_faults (adaptation.leakage = 0.2)", "limits_step_faults", []))
    rows = []
    for label, name, sets in cases:
        s = load_scenario(name, [f"simulation.stop={LONG_STOP}"] + sets)
        tr, lost = _run(s, "ftc_constrained")
        t, rho = tr.time, tr["controller.rho_hat_1"]
        if lost is not None:
            reason = lost.reason.replace("|", "\\|")  # a table cell
            rows.append(f"| {label} | lost its depth at {lost.time:.1f} s ({reason}) | | | | |")
            continue
        err = window_max(t, tr["plant.z"] - tr["controller.z_d"], LONG_STOP - 20.0, LONG_STOP)
        before, last = window_max(t, rho, 100.0, 200.0), window_max(t, rho, 200.0, 300.0)
        rows.append(f"| {label} | ok | {err:.4f} | {before:.3g} | {last:.3g} | {last / before:.2f} |")
    return rows


def noise_sweep(out: Path) -> list[str]:
    """The suite's noise and pitch bias scaled by 0 to 4 per law on realistic_sensors: max |z - z_d| over 12-20 s
    and the fin's rate rms, a table row per scale; the figure ``out/beyond/noise_sweep.png``."""
    base = load_scenario(REALISTIC_SCENARIO)
    nominal = {k: base.values[k.split(".")[0]][k.split(".", 1)[1]] for k in NOISE_KEYS}
    found: dict = {law: [] for law in REALISTIC_LAWS}
    rows = []
    for scale in NOISE_SCALES:
        s = load_scenario(REALISTIC_SCENARIO, [f"{k}={scale * v!r}" for k, v in nominal.items()])
        cells = []
        for law in REALISTIC_LAWS:
            tr, lost = _run(s, law)
            if lost is not None:
                found[law].append(np.nan)
                cells.append(f"lost at {lost.time:.2f} s")
                continue
            err = window_max(tr.time, tr["plant.z"] - tr["controller.z_d"], 12.0, s.stop)
            found[law].append(err)
            cells.append(f"{err:.4f} m, {_fin_quality(tr, s, law, 2.0, s.stop)[0]:.0f} deg/s")
        rows.append(f"| {scale:g} | " + " | ".join(cells) + " |")
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for law, errs in found.items():
        ax.plot(NOISE_SCALES, errs, marker="o", label=law)
    ax.axhline(0.05, color="grey", linestyle=":", label="success bound 0.05 m")
    ax.set_xlabel("noise and pitch bias, multiple of the realistic_sensors suite")
    ax.set_ylabel("max |z - z_d|, 12-20 s [m]")
    ax.set_yscale("log")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "beyond" / "noise_sweep.png", dpi=100)
    plt.close(fig)
    return rows


def realistic_values(out: Path, campaigns: Path) -> dict[str, str]:
    """The template values of the section."""
    return {"realistic_table": "\n".join(realistic_rows()), "long_run_table": "\n".join(long_run_rows()),
            "noise_sweep": "\n".join(noise_sweep(out)),
            "noise_campaign": "\n".join(campaign_lines(campaigns / "noise_monte_carlo")),
            "long_campaign": "\n".join(campaign_lines(campaigns / "long_monte_carlo"))}
