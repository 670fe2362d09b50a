"""The controller's state estimator (beyond the paper; docs/MODEL.md, "State estimation"): a constant-gain extended
Kalman filter on the nominal model (16)-(17), fed by the measured signals at their own rates and delays and driven by
the deflections the servos report.

State x = (z, theta, w, q, d_w, d_q): the vehicle's state and two disturbance accelerations, random walks that take
up what the nominal model does not know (an actuator's lost effectiveness (41), its bias (42), a model mismatch)::

    z' = -V theta + w,   theta' = q,   (w', q') = B_bar x2 + C_bar u + F_g_bar + F_p_bar(theta, w) + (d_w, d_q)

with u the positions the servos report.  Between samples the estimate follows that model (one explicit Euler step per
communication step h; its transition matrix F = I + A h is the one the gains are designed on).  At a signal's sample
the estimate is corrected by the innovation of that signal alone (sequential scalar updates) with a gain of the
periodic steady state of the Kalman filter of the linear model (A at level flight, inside the planing band, where (16)
is exactly linear), one gain per sample of the signals' common cycle.  A delayed signal's innovation is taken against
the estimate of its time of validity and applied through F^m, m = delay / h (Larsen, Andersen, Ravn and Poulsen,
"Incorporation of time delayed measurements in a discrete-time Kalman filter", Proc. 37th IEEE CDC, 1998).  The gains
are constant, so the runtime cost is that of a Luenberger observer (Simon, Optimal State Estimation, Wiley 2006,
section 7.3: the steady-state Kalman filter).

A pitch bias b is not observable together with (d_w, d_q): theta + b, w + V b and d - B_bar (V b, 0) explain the same
measurements; the estimate then carries the bias, and the law holds the depth at a pitch off by b (the depth channel
of (23) depends on w - V theta = z', which the depth sensor sees).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import Any, Mapping, NamedTuple

from .linalg import Matrix, identity, matmul, transpose
from .nominal import NominalModel
from .parameters import ESTIMATOR_SPECS, SENSOR_SIGNALS, default
from .windows import TIME_TOLERANCE

#: the estimated quantities, in the order of the estimate
ESTIMATED = ("z", "theta", "w", "q", "d_w", "d_q")
_SIGNALS = tuple(SENSOR_SIGNALS)
#: the estimator's most samples in the cycle of its signals' periods (the gain table's length)
MAX_CYCLE = 100000


@dataclass(frozen=True)
class SignalBelief:
    """What the estimator believes of one sensor: measured or not, sample period (0 = every sample), delay, noise
    std; and the initial estimate of an unmeasured signal."""

    measured: bool = True
    period: float = 0.0
    delay: float = 0.0
    std: float = 1.0
    initial: float = 0.0


@dataclass(frozen=True)
class EstimatorConfig:
    """The estimator's parameters (:data:`~.parameters.ESTIMATOR_SPECS`, under ``estimator.``)."""

    enabled: bool = False
    signals: tuple[SignalBelief, ...] = tuple(SignalBelief(std=default(ESTIMATOR_SPECS, f"{s}.std"))
                                              for s in _SIGNALS)
    accel_noise: tuple[float, float] = (default(ESTIMATOR_SPECS, "accel_noise_w"),
                                        default(ESTIMATOR_SPECS, "accel_noise_q"))
    disturbance_noise: tuple[float, float] = (default(ESTIMATOR_SPECS, "disturbance_w"),
                                              default(ESTIMATOR_SPECS, "disturbance_q"))
    feedforward: bool = default(ESTIMATOR_SPECS, "feedforward")
    planing_model: int = default(ESTIMATOR_SPECS, "planing_model")  # a code of parameters.ESTIMATOR_PLANING

    @classmethod
    def from_values(cls, v: Mapping[str, Any]) -> "EstimatorConfig":
        """From checked flat values named as in :data:`~.parameters.ESTIMATOR_SPECS`."""
        signals = tuple(SignalBelief(v[f"{s}.measured"], v[f"{s}.period"], v[f"{s}.delay"], v[f"{s}.std"],
                                     v[f"{s}.initial"]) for s in _SIGNALS)
        return cls(v["enabled"], signals, (v["accel_noise_w"], v["accel_noise_q"]),
                   (v["disturbance_w"], v["disturbance_q"]), v["feedforward"], v["planing_model"])

    @cached_property
    def measured(self) -> tuple[int, ...]:
        """Indices (into z, theta, w, q) of the signals the estimator takes."""
        return tuple(i for i, b in enumerate(self.signals) if b.measured)

    @cached_property
    def longest_delay(self) -> float:
        """The longest delay of a measured signal: how far back the estimator keeps its estimates."""
        return max((self.signals[i].delay for i in self.measured), default=0.0)


def linear_model(model: NominalModel) -> Matrix:
    """A of the estimator's model at level flight inside the planing band (F_p_bar = 0 there, (16) is linear)."""
    V = model.vehicle.V
    (b11, b12), (b21, b22) = model.B_bar
    return [[0.0, -V, 1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, b11, b12, 1.0, 0.0],
            [0.0, 0.0, b21, b22, 0.0, 1.0],
            [0.0] * 6,
            [0.0] * 6]


def _steps(period: float, h: float) -> int:
    """A period in communication steps (at least one)."""
    return max(1, round(period / h))


class GainTable(NamedTuple):
    """The periodic steady-state gains: per estimator signal (index into z, theta, w, q), its period in steps and
    one gain (6-vector, already through F^m for a delay of m steps) per sample in the cycle."""

    periods: dict
    gains: dict


def _propagate(p: Matrix, f: Matrix, ft: Matrix, q: list[float]) -> Matrix:
    fp = matmul(matmul(f, p), ft)
    for i, qi in enumerate(q):
        fp[i][i] += qi
    return fp


@lru_cache(maxsize=32)
def steady_state_gains(config: EstimatorConfig, model: NominalModel, h: float, tol: float = 1e-10,
                       max_cycles: int = 20000) -> GainTable:
    """The gains of the periodic steady state of the discrete Kalman filter of the linear model (F = I + A h,
    Q = diag(0, 0, qw, qq, dw, dq) h, R = std^2 per signal), iterated from a large covariance until the gains of a
    whole cycle change by less than ``tol``; ValueError when the cycle is longer than :data:`MAX_CYCLE` samples or
    the iteration does not settle."""
    a = linear_model(model)
    f = [[(1.0 if i == j else 0.0) + h * a[i][j] for j in range(6)] for i in range(6)]
    ft = transpose(f)
    q = [0.0, 0.0, config.accel_noise[0] * h, config.accel_noise[1] * h, config.disturbance_noise[0] * h,
         config.disturbance_noise[1] * h]
    measured = config.measured
    periods = {i: _steps(config.signals[i].period, h) for i in measured}
    cycle = 1
    for n in periods.values():
        cycle = cycle * n // math.gcd(cycle, n)
        if cycle > MAX_CYCLE:
            raise ValueError(f"the estimator's sensor periods have a common cycle of more than {MAX_CYCLE} samples")
    # F^m of each delay (Larsen et al. 1998)
    delay_map = {}
    for i in measured:
        m = round(config.signals[i].delay / h)
        fm = identity(6)
        for _ in range(m):
            fm = matmul(f, fm)
        delay_map[i] = fm
    p = [[1e4 if i == j else 0.0 for j in range(6)] for i in range(6)]
    events = sorted({k for k in range(cycle) for i in measured if k % periods[i] == 0})
    gaps = [(events[(e + 1) % len(events)] - k) % cycle or cycle for e, k in enumerate(events)]
    # the prediction over each distinct gap: F^g and its accumulated process noise
    jumps = {}
    for g in set(gaps):
        fg, pg = identity(6), [[0.0] * 6 for _ in range(6)]
        for _ in range(g):
            fg = matmul(f, fg)
            pg = _propagate(pg, f, ft, q)
        jumps[g] = (fg, transpose(fg), pg)
    previous = None
    for _ in range(max_cycles):
        table: dict = {i: [] for i in measured}
        for k, g in zip(events, gaps):
            for i in measured:
                if k % periods[i]:
                    continue
                r = config.signals[i].std ** 2
                s = p[i][i] + r
                k_vec = [p[j][i] / s for j in range(6)]
                row = list(p[i])
                p = [[p[a_][b] - k_vec[a_] * row[b] for b in range(6)] for a_ in range(6)]
                fm = delay_map[i]
                table[i].append(tuple(sum(fm[a_][b] * k_vec[b] for b in range(6)) for a_ in range(6)))
            fg, fgt, pg = jumps[g]
            p = matmul(matmul(fg, p), fgt)
            p = [[x + y for x, y in zip(rp, rq)] for rp, rq in zip(p, pg)]
        if previous is not None and all(abs(x - y) <= tol * (1.0 + abs(y)) for i in measured
                                        for gk, gp in zip(table[i], previous[i]) for x, y in zip(gk, gp)):
            return GainTable(periods, {i: tuple(g) for i, g in table.items()})
        previous = table
    raise ValueError("the estimator's Riccati iteration did not settle: is every state observable from the "
                     "measured signals?")


class EstimatorMemory(NamedTuple):
    """What the estimator keeps between samples: the predicted estimate at the next sample (None before the
    first), each signal's next sample index, the past estimates of delayed signals as (t, (z, theta, w, q)), and the
    step the gains were designed for (0 before the first step)."""

    x: tuple | None = None
    next_sample: tuple = (0,) * len(_SIGNALS)
    history: tuple = ()
    h: float = 0.0


def _due(t: float, start: float, period: float, j: int) -> bool:
    return period == 0.0 or t >= start + j * period - TIME_TOLERANCE


def _delayed(history: tuple, t: float, x: tuple) -> tuple:
    """The estimate (z, theta, w, q) at time t of the history (the oldest before it reaches back; x without one)."""
    best = None
    for ti, xi in history:
        if ti <= t + TIME_TOLERANCE:
            best = xi
        else:
            break
    if best is None:
        return history[0][1] if history else x
    return best


def corrected(memory: EstimatorMemory, measured: tuple, t: float, start: float, config: EstimatorConfig,
              table: GainTable | None) -> tuple[tuple, tuple]:
    """(the estimate at t after the corrections of the signals sampled at t, their next sample indices)."""
    x = memory.x
    nxt = list(memory.next_sample)
    if x is None:  # the first sample: the measured signals as they are, the unmeasured at their initial guess
        x = tuple(measured[i] if b.measured else b.initial for i, b in enumerate(config.signals)) + (0.0, 0.0)
        for i in config.measured:
            nxt[i] = 1
        return x, tuple(nxt)
    x = list(x)
    for i, b in enumerate(config.signals):
        if not b.measured or not _due(t, start, b.period, nxt[i]):
            continue
        gains = table.gains[i]
        k = gains[nxt[i] % len(gains)]  # the j-th sample's place in the cycle
        if b.delay > 0.0:
            innovation = measured[i] - _delayed(memory.history, t - b.delay, x)[i]
        else:
            innovation = measured[i] - x[i]
        for j in range(6):
            x[j] += k[j] * innovation
        nxt[i] += 1
    return tuple(x), tuple(nxt)


def servo_positions(reported: tuple[float, float], command: tuple[float, float], limits, h: float
                    ) -> tuple[float, float]:
    """Where the servos will be over the next step as the estimator believes: from the positions they reported
    towards the command just issued, within the believed rate and magnitude limits (``limits``: the law's
    :class:`~.laws.law.ActuatorLimits`).  A servo that does not follow (stuck) reports so at the next sample."""
    out = []
    for p, u, r, m in zip(reported, command, limits.rate, limits.u_max):
        move = u - p
        if r < math.inf:
            move = max(-r * h, min(r * h, move))
        out.append(max(-m, min(m, p + move)))
    return out[0], out[1]


def predicted(x: tuple, positions: tuple[float, float], model: NominalModel, h: float) -> tuple:
    """The estimate at t + h from x at t along the estimator's model, one explicit Euler step (module docstring)."""
    z, theta, w, q, dw, dq = x
    acc = model.x2_dot(w, q, theta, positions)
    V = model.vehicle.V
    return (z + h * (w - V * theta), theta + h * q, w + h * (acc[0] + dw), q + h * (acc[1] + dq), dw, dq)


def advanced(memory: EstimatorMemory, x: tuple, next_sample: tuple, positions: tuple[float, float], t: float,
             h: float, config: EstimatorConfig, model: NominalModel) -> EstimatorMemory:
    """The memory at t + h: the prediction from the corrected x, and x at t in the delayed signals' history."""
    longest = config.longest_delay
    history = memory.history
    if longest > 0.0:
        # the history is in time order: drop from its front what no delayed sample will ask for any more
        cutoff = t - longest - h - TIME_TOLERANCE
        old = 0
        while old < len(history) and history[old][0] < cutoff:
            old += 1
        history = history[old:] + ((t, x[:4]),)
    return EstimatorMemory(predicted(x, positions, model, h), next_sample, history, memory.h or h)
