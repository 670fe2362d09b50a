"""Level-flight trims (beyond the paper): the pitch and deflections at which the vehicle flies level and steady,
with one actuator locked at a given angle (docs/BEYOND.md, "Trim feasibility with a locked actuator").

Level and steady flight is q = 0, z' = 0 and w' = q' = 0 in (1)-(2).  With q = 0, z' = w cos(theta) -
V sin(theta) = 0 gives w = V tan(theta), and w' = q' = 0 is F_z = M_z = 0 (J of (2) is invertible), the sums
(3)-(4) of gravity (5), fin (14), cavitator (8) and planing (9).  With one actuator locked at an angle, the
unknowns are theta and the other actuator's deflection, two equations in two unknowns.  One of them gives the
free deflection at a given pitch (the locked cavitator: M_z = 0 is linear in delta_f; the locked fin: F_z = 0
is monotone in delta_c, solved by bisection), which leaves one equation in theta: its roots are bracketed on a
grid of pitches and found by bisection, so every trim in the range is found (the force balance of a locked
cavitator is nearly flat in theta while the tail is inside the cavity, which a Newton iteration on both
unknowns does not survive: away from the one locked angle that trims inside the cavity, the balance is reached
with the tail planing on the cavity wall).  The cavitator makes no pitch moment
(it acts at the body origin, Eq 8), so with the fin locked M_z = 0 fixes theta alone and the cavitator can only
hold the force balance at that pitch.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .plant import (
    Envelope,
    cavitator_force,
    check_envelope,
    dive_plane_derivatives,
    fin_force,
    gravity_force,
    planing_force,
    planing_immersion,
)
from .specs import EnvelopeError
from .vehicle import VehicleParams

#: the actuators an analysis can lock
LOCKABLE = ("fin", "cavitator")


@dataclass(frozen=True)
class Trim:
    """A level-flight trim: pitch theta and body-z velocity w = V tan(theta), rad and m/s; both deflections,
    rad; ``on_wall`` when the tail planes on the cavity wall (Eq 13: the planing force (9) takes part in the
    balance); ``feasible`` when the free actuator is within its limit and the state within the model's
    envelope, else ``reason`` says why not; ``pitch_stable``, with the fin locked, whether the linearisation's
    (theta, w, q) part is stable with both deflections fixed (None with the cavitator locked)."""

    theta: float
    w: float
    delta_f: float
    delta_c: float
    on_wall: bool
    feasible: bool
    reason: str = ""
    pitch_stable: bool | None = None


def _jacobian(f, x: list[float], step: float) -> list[list[float]]:
    """Columns d f / d x_j by central differences."""
    cols = []
    for j in range(len(x)):
        hi, lo = list(x), list(x)
        hi[j] += step
        lo[j] -= step
        fh, fl = f(hi), f(lo)
        cols.append([(a - b) / (2.0 * step) for a, b in zip(fh, fl)])
    return [list(r) for r in zip(*cols)]


def linearised(free: int, angle: float, theta: float, w: float, u: float, p: VehicleParams, planing: str):
    """(A, b) of the full model (1)-(15) at (z, theta, w, 0) with the free deflection u (``free``: 0 the fin, 1 the
    cavitator), the locked one at ``angle``: central differences."""
    def rates(x, v):
        df, dc = (v, angle) if free == 0 else (angle, v)
        return dive_plane_derivatives(tuple(x), df, dc, p, planing)

    x0 = [0.0, theta, w, 0.0]
    return (_jacobian(lambda x: rates(x, u), x0, 1e-7),
            [r[0] for r in _jacobian(lambda v: rates(x0, v[0]), [u], 1e-7)])


def pitch_is_stable(a4) -> bool:
    """The linearisation's (theta, w, q) part is Hurwitz (depth, an integrator, left out): its characteristic
    polynomial s^3 + c1 s^2 + c2 s + c3 has c1, c3 > 0 and c1 c2 > c3 (Routh-Hurwitz)."""
    m = [row[1:] for row in a4[1:]]
    c1 = -(m[0][0] + m[1][1] + m[2][2])
    c2 = (m[0][0] * m[1][1] - m[0][1] * m[1][0] + m[0][0] * m[2][2] - m[0][2] * m[2][0]
          + m[1][1] * m[2][2] - m[1][2] * m[2][1])
    c3 = -(m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
           + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))
    return c1 > 0.0 and c3 > 0.0 and c1 * c2 > c3


def level_forces(theta: float, delta_f: float, delta_c: float, p: VehicleParams,
                 planing: str = "paper") -> tuple[float, float]:
    """(F_z, M_z) of (3)-(4) in level flight at pitch theta: q = 0 and w = V tan(theta)."""
    w = p.V * math.tan(theta)
    fg, mg = gravity_force(theta, p)
    ff, mf = fin_force(w, 0.0, delta_f, p)
    fp, mp = planing_force(theta, w, p, planing)
    return fg + ff + cavitator_force(w, delta_c, p) + fp, mg + mf + mp


def level_fin(theta: float, delta_c: float, p: VehicleParams, planing: str = "paper") -> float:
    """The fin deflection of zero pitch moment M_z in level flight at pitch theta with the cavitator at delta_c
    (M_z of :func:`level_forces` is linear in delta_f)."""
    m0 = level_forces(theta, 0.0, delta_c, p, planing)[1]
    m1 = level_forces(theta, 1.0, delta_c, p, planing)[1]
    return -m0 / (m1 - m0)


#: the pitches searched for trims, rad: +-10 deg (the envelope's attack angle is 10 deg by default)
THETA_RANGE = (-math.radians(10.0), math.radians(10.0))
_GRID = 800


def _bisect(f, a: float, b: float, fa: float) -> float:
    """A root of f in [a, b], f(a) = fa and f(b) of the other sign."""
    for _ in range(200):
        m = 0.5 * (a + b)
        fm = f(m)
        if fm == 0.0 or b - a < 1e-15:
            return m
        if (fm < 0.0) == (fa < 0.0):
            a, fa = m, fm
        else:
            b = m
    return 0.5 * (a + b)


def _roots(f, a: float, b: float, n: int) -> list[float]:
    """Every root of f on [a, b] that a grid of n intervals brackets."""
    xs = [a + (b - a) * k / n for k in range(n + 1)]
    fs = [f(x) for x in xs]
    out = []
    for k in range(n):
        if fs[k] == 0.0:
            out.append(xs[k])
        elif (fs[k] < 0.0) != (fs[k + 1] < 0.0) and math.isfinite(fs[k]) and math.isfinite(fs[k + 1]):
            out.append(_bisect(f, xs[k], xs[k + 1], fs[k]))
    return out


def level_trims(locked: str, angle: float, p: VehicleParams = VehicleParams(), planing: str = "paper",
                u_max: float = math.inf, envelope: Envelope = Envelope()) -> list[Trim]:
    """Every level-flight trim with actuator ``locked`` held at ``angle`` (rad), pitch within
    :data:`THETA_RANGE`: those with the tail inside the cavity first, each group by increasing free deflection;
    each says whether it is feasible (the free actuator within ``u_max``, the state within ``envelope``).
    Parameters as :func:`level_trim`."""
    if locked not in LOCKABLE:
        raise ValueError(f"locked must be one of {LOCKABLE}, not {locked!r}")
    scale = p.M * p.g
    trims = []
    if locked == "cavitator":
        def fin_for(theta):
            return level_fin(theta, angle, p, planing)
        for theta in _roots(lambda th: level_forces(th, fin_for(th), angle, p, planing)[0] / scale,
                            *THETA_RANGE, _GRID):
            trims.append((theta, fin_for(theta), angle))
    else:
        for theta in _roots(lambda th: level_forces(th, angle, 0.0, p, planing)[1] / scale, *THETA_RANGE, _GRID):
            def force(dc, th=theta):
                return level_forces(th, angle, dc, p, planing)[0] / scale
            lo, hi = -math.pi / 4, math.pi / 4
            if (force(lo) < 0.0) != (force(hi) < 0.0):
                trims.append((theta, angle, _bisect(force, lo, hi, force(lo))))
    out = []
    for theta, df, dc in trims:
        free = dc if locked == "fin" else df
        w = p.V * math.tan(theta)
        stable = pitch_is_stable(linearised(1, angle, theta, w, dc, p, planing)[0]) if locked == "fin" else None
        reason = ""
        if abs(free) > u_max:
            other = "cavitator" if locked == "fin" else "fin"
            reason = f"the {other} would need {math.degrees(free):.1f} deg, beyond its {math.degrees(u_max):g} deg"
        else:
            try:
                check_envelope((0.0, theta, w, 0.0), 0.0, p, envelope)
            except EnvelopeError as e:
                reason = f"outside the envelope: {e.reason}"
        out.append(Trim(theta, w, df, dc, planing != "off" and planing_immersion(theta, p) > 0.0, reason == "", reason,
                        stable))
    return sorted(out, key=lambda t: (t.on_wall, abs(t.delta_c if locked == "fin" else t.delta_f)))


def level_trim(locked: str, angle: float, p: VehicleParams = VehicleParams(), planing: str = "paper",
               u_max: float = math.inf, envelope: Envelope = Envelope()) -> Trim | None:
    """The level-flight trim with actuator ``locked`` ("fin" or "cavitator") held at ``angle`` (rad).

    Parameters
    ----------
    locked : {"fin", "cavitator"}
        The locked actuator; the other one is free.
    angle : float
        Its deflection, rad.
    p : VehicleParams
        The vehicle (Table 1).
    planing : str
        The planing model (docs/MODEL.md).
    u_max : float
        The free actuator's magnitude limit, rad.
    envelope : Envelope
        The model's envelope the trim must lie in.

    Returns
    -------
    Trim or None
        The first feasible trim of :func:`level_trims` (inside the cavity if there is one, then the smallest free
        deflection); if none is feasible, the first infeasible one, its ``reason`` saying why; None when there
        is no trim with |theta| <= 10 deg.
    """
    trims = level_trims(locked, angle, p, planing, u_max, envelope)
    return next((t for t in trims if t.feasible), trims[0] if trims else None)


def free_trim(p: VehicleParams = VehicleParams(), planing: str = "paper", theta: float = 0.0) -> tuple[float, float]:
    """(delta_f, delta_c) of level flight at pitch ``theta`` with both actuators free: F_z = M_z = 0 of
    :func:`level_forces`, by Newton's method with a difference Jacobian from (0, 0) (the forces are nearly linear
    in the deflections)."""
    u = [0.0, 0.0]
    scale = p.M * p.g
    for _ in range(30):
        f = level_forces(theta, u[0], u[1], p, planing)
        if abs(f[0]) + abs(f[1]) / p.L < 1e-12 * scale:
            break
        d = 1e-7
        fa = level_forces(theta, u[0] + d, u[1], p, planing)
        fb = level_forces(theta, u[0], u[1] + d, p, planing)
        j = ((fa[0] - f[0]) / d, (fb[0] - f[0]) / d), ((fa[1] - f[1]) / d, (fb[1] - f[1]) / d)
        det = j[0][0] * j[1][1] - j[0][1] * j[1][0]
        u[0] -= (j[1][1] * f[0] - j[0][1] * f[1]) / det
        u[1] -= (-j[1][0] * f[0] + j[0][0] * f[1]) / det
    return u[0], u[1]
