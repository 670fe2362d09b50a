"""ftc_active's law for one locked actuator (docs/MODEL.md, "Active FTC", "Reconfiguration"; the derivation in
model/laws/ftc_active.py's docstring): the level trim with the actuator locked, the LQR gain of the free one, the
two walls' designs with the cavitator locked, and the commands they give.
"""
from __future__ import annotations

import math
from typing import NamedTuple

from ..level_flight import LOCKABLE, level_fin, level_trim, level_trims, linearised
from ..linalg import lqr_gain
from ..nominal import NominalModel
from .active_config import ActiveConfig


class Reconfiguration(NamedTuple):
    """The law for one locked actuator: the trim it regulates to and the LQR gain of the free actuator.

    ``serves`` is "depth" (``gain`` over (z - z_d, theta - theta*, w - w*, q, sigma_z)) or, with the cavitator
    locked, "walls" (``walls``: a "depth" design on the upper and on the lower wall); ``free`` is the free
    actuator's index (0 fin, 1 cavitator); ``feasible`` is the trim's (:class:`~..level_flight.Trim`), ``reason``
    says why not."""

    locked: str
    angle: float
    free: int
    serves: str
    theta: float
    w: float
    u_trim: float
    gain: tuple[float, ...]
    feasible: bool
    reason: str = ""
    walls: tuple["Reconfiguration", ...] = ()


def _depth_gain(a4, b4, cfg: ActiveConfig) -> tuple[float, ...]:
    """The LQR gain over (z - z_d, theta - theta*, w - w*, q, sigma_z) of (A, b) with sigma' = z - z_d."""
    a = [row + [0.0] for row in a4] + [[1.0, 0.0, 0.0, 0.0, 0.0]]
    b = [[x] for x in b4] + [[0.0]]
    q = [[0.0] * 5 for _ in range(5)]
    for i, wgt in enumerate((cfg.weight_depth, cfg.weight_pitch, 0.1 * cfg.weight_rates, cfg.weight_rates,
                             cfg.weight_integral)):
        q[i][i] = wgt
    return tuple(lqr_gain(a, b, q, [[cfg.weight_input]])[0])


def _fin_locked_trim(angle: float, p, planing: str, u_max_free: float):
    """With the fin locked, the first feasible trim (:func:`~..level_flight.level_trims`' order) whose pitch dynamics
    are stable: the pitch cannot be controlled, so a trim whose pitch mode diverges (on the upper wall, about 45 /s
    with the fin at 10-22 deg) cannot be held; else the first stable one (the law clips the cavitator to its limit);
    else :func:`~..level_flight.level_trim`'s."""
    trims = level_trims("fin", angle, p, planing, u_max_free)
    stable = [t for t in trims if t.pitch_stable]
    if stable:
        return next((t for t in stable if t.feasible), stable[0])
    return next((t for t in trims if t.feasible), trims[0] if trims else None)


#: the walls' designs are linearised this far into the wall beyond the band |theta| <= (R_c - R)/L, rad
WALL_MARGIN = math.radians(0.1)


def reconfiguration(locked: str, angle: float, model: NominalModel, u_max_free: float,
                    cfg: ActiveConfig) -> Reconfiguration:
    """The reconfigured law with actuator ``locked`` held at ``angle`` (rad), designed on the controller's
    nominal model (see the module docstring); ``u_max_free`` is the free actuator's magnitude limit."""
    if locked not in LOCKABLE:
        raise ValueError(f"locked must be one of {LOCKABLE}, not {locked!r}")
    p, planing = model.vehicle, model.planing_model
    free = 0 if locked == "cavitator" else 1
    trim = (_fin_locked_trim(angle, p, planing, u_max_free) if locked == "fin"
            else level_trim(locked, angle, p, planing, u_max_free))
    if trim is None:
        theta, w, u_trim, feasible, reason = 0.0, 0.0, 0.0, False, "no level trim with |theta| <= 10 deg"
    else:
        theta, w, feasible, reason = trim.theta, trim.w, trim.feasible, trim.reason
        u_trim = max(-u_max_free, min(u_max_free, trim.delta_f if free == 0 else trim.delta_c))
    if locked == "cavitator":
        # the fin cannot change the vertical speed inside the cavity (module docstring): a design on each wall,
        # the trim's own on its side, and the law rides the wall whose planing force pushes the way depth needs
        band = p.planing_threshold
        walls = []
        for side in (1.0, -1.0):
            if trim is not None and trim.on_wall and theta * side > 0.0:
                th, wv, uf = theta, w, u_trim
            else:
                th = side * (band + WALL_MARGIN)
                wv = p.V * math.tan(th)
                uf = max(-u_max_free, min(u_max_free, level_fin(th, angle, p, planing)))
            a4, b4 = linearised(free, angle, th, wv, uf, p, planing)
            walls.append(Reconfiguration(locked, angle, free, "depth", th, wv, uf, _depth_gain(a4, b4, cfg),
                                         feasible, reason))
        return Reconfiguration(locked, angle, free, "walls", theta, w, u_trim, (), feasible, reason, tuple(walls))
    a4, b4 = linearised(free, angle, theta, w, u_trim, p, planing)
    return Reconfiguration(locked, angle, free, "depth", theta, w, u_trim, _depth_gain(a4, b4, cfg), feasible, reason)


def wall_side(x: tuple, z_d: float, side: int, cfg: ActiveConfig, V: float, band: float) -> int:
    """The wall to ride (0 upper, 1 lower: the order of ``Reconfiguration.walls``): the upper wall's planing
    force pushes down (+z), the lower's up; the law changes walls when the tail has left the current one
    (|theta| inside the band (R_c - R)/L or beyond it on the other side) and e = z - z_d + ``reconfig.wall_lead``
    z' is beyond +-``reconfig.wall_band`` on the side the current wall makes worse."""
    z, theta, w, _ = x
    on_wall = theta > band if side == 0 else theta < -band
    if on_wall:
        return side
    e = z - z_d + cfg.wall_lead * (w * math.cos(theta) - V * math.sin(theta))
    if e < -cfg.wall_band:
        return 0
    if e > cfg.wall_band:
        return 1
    return side


def probe_command(trim: float, lock_angle: float, release_threshold: float) -> float:
    """What the law asks of a locked actuator, so that it shows when it moves again: its two-actuator trim; or,
    when that lies within twice ``fdi.release_threshold`` of the lock angle (a servo freed there would stop
    short of the release), the lock angle moved by twice the threshold towards the trim."""
    if abs(trim - lock_angle) > 2.0 * release_threshold:
        return trim
    return lock_angle + math.copysign(2.0 * release_threshold, trim - lock_angle)


def reconfigured_command(rc: Reconfiguration, x: tuple, z_d: float, sigma: float, side: int = 0) -> float:
    """The free actuator's command u = u* - K e (before the limits); on the walls, that of wall ``side``."""
    z, theta, w, q = x
    if rc.serves == "walls":
        rc = rc.walls[side]
    e = (z - z_d, theta - rc.theta, w - rc.w, q, sigma)
    return rc.u_trim - sum(k * v for k, v in zip(rc.gain, e))
