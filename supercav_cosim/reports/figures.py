"""The figures every report draws alike: matplotlib without a screen, the states' panels and a run's figure
(``run --plot``)."""
from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np

from ..cosim.trajectory import Trajectory
from ..loop.scenario import Scenario

#: signal -> (column, reference column, axis label, scale to the unit shown)
SIGNALS = {
    "z": ("plant.z", "controller.z_d", "z [m]", 1.0),
    "theta": ("plant.theta", "controller.theta_d", "theta [deg]", 180 / math.pi),
    "w": ("plant.w", "controller.w_d", "w [m/s]", 1.0),
    "q": ("plant.q", "controller.q_d", "q [deg/s]", 180 / math.pi),
}


def pyplot():
    """matplotlib.pyplot on the Agg backend (no screen needed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


#: characters per line of a figure title (a 15-inch figure at 10 pt holds about 180)
TITLE_WIDTH = 150


def wrapped_title(text: str, width: int = TITLE_WIDTH) -> str:
    """``text`` on lines of at most ``width`` characters, whitespace collapsed: a title is wrapped, never cut."""
    return textwrap.fill(" ".join(text.split()), width=width, break_long_words=False, break_on_hyphens=False)


def scenario_figure(path: Path, scenario: Scenario, runs: dict[str, Trajectory],
                    outcomes: dict[str, dict] | None = None) -> Path:
    """One figure of a run (``run --plot``): z, theta, w, q against their references, the commanded and applied
    deflections, rho_hat; every law overlaid; the fault onset and any divergence marked."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 3, figsize=(15, 9), sharex=True)
    onset = scenario.fault_onset
    panels = [(axes[0][0], "z"), (axes[0][1], "theta"), (axes[1][0], "w"), (axes[1][1], "q")]
    for law, tr in runs.items():
        for ax, sig in panels:
            col, ref, label, k = SIGNALS[sig]
            line, = ax.plot(tr.time, k * tr[col], lw=1.0, label=law)
            ax.plot(tr.time, k * tr[ref], "--", lw=0.8, color=line.get_color(), alpha=0.7)
            ax.set_ylabel(label)
        for ax, col, label in ((axes[0][2], "fin", "fin [deg]"), (axes[1][2], "cavitator", "cavitator [deg]")):
            c = "f" if col == "fin" else "c"
            line, = ax.plot(tr.time, np.degrees(tr[f"controller.delta_{c}_cmd"]), lw=0.8, label=f"{law} command")
            ax.plot(tr.time, np.degrees(tr[f"faults.delta_{c}"]), "--", lw=0.8, color=line.get_color(),
                    label=f"{law} applied")
            ax.set_ylabel(label)
        for ax, col in ((axes[2][0], "controller.rho_hat_1"), (axes[2][1], "controller.rho_hat_2")):
            ax.plot(tr.time, tr[col], lw=1.0, label=law)
            ax.set_ylabel(col.split(".")[1])
        if outcomes and outcomes.get(law, {}).get("outcome") == "diverged":
            for ax in [a for row in axes for a in row][:-1]:
                ax.axvline(outcomes[law]["diverged_at"], color="red", lw=0.8, ls="-.")
    for ax in [a for row in axes for a in row][:-1]:
        if onset is not None:
            ax.axvline(onset, color="grey", lw=0.8, ls=":")
        ax.grid(alpha=0.3)
    axes[2][2].axis("off")
    axes[2][2].text(0.0, 0.5, "dashed: reference (states) or applied deflection\ndotted grey: fault onset\n"
                    "dash-dot red: left the model's envelope", fontsize=9)
    for ax in (axes[0][0], axes[0][2], axes[2][0]):
        ax.legend(fontsize=7)
    for ax in axes[-1][:2]:
        ax.set_xlabel("t [s]")
    fig.suptitle(wrapped_title(f"{scenario.name}: {scenario.description}"), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path
