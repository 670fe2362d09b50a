"""ftc_active (beyond the paper): the constrained FTC plus detection and isolation of a locked actuator from the
positions the servos report, and reconfiguration to the remaining actuator (docs/MODEL.md, "Active FTC").

Detection and isolation, per actuator, at each sample t_k: the servo reports its position p_k (held from the
sample before), and the law knows the command u_k-1 it issued then, within the limits it believes in, so a
healthy servo with those limits has reached it exactly.  The residual is r_k = |p_k - u_k-1|.

* detected: r_k > ``fdi.residual_threshold``;
* isolated as locked at p_k: detected and the position still, |p_k - p_k-1| <= ``fdi.motion_threshold`` dt,
  on every sample for ``fdi.persistence`` seconds (a slow servo moves, so it is not taken for a lock);
* released (back to the constrained FTC): |p_k - lock angle| > ``fdi.release_threshold``;
* slow: detected and moving, through ``fdi.persistence`` seconds, never faster than 0.95 of the rate the law
  believes in: the law is given the fastest speed seen as that actuator's rate limit from then on, and its command
  filter starts again from the position that servo reports (it then asks for no more than the servo does, from
  where the servo is, which command-filtered backstepping needs).

Loss of effectiveness and the additive fault act after the servo's position (Eq 18), so they leave r = 0:
they are the adaptive law's business, not the monitor's.

Reconfiguration: the locked actuator's deflection is a known input.  The level-flight trim with it locked
(:func:`~.trim.level_trim`, on the controller's nominal model) gives the pitch theta*, the body-z velocity w*
and the free actuator's deflection u*; the full model (1)-(15) with the nominal parameters is linearised there
(central differences) and the free actuator is given the LQR state feedback with integral action on depth,

    u = u* - K (z - z_d, theta - theta*, w - w*, q, sigma),  sigma' = z - z_d,

K = R^-1 B' P from the Riccati equation (:func:`~.linalg.lqr_gain`).  With the cavitator locked the fin
cannot serve depth inside the cavity.  Eliminating the fin's force and moment from (2)-(4) gives

    d/dt [ (I_y + L M x_cg) q - M (x_cg + L) w + V M (x_cg + L) theta ] = M_g + M_p - L (F_g + F_c + F_p),

whose right side holds no fin term and, inside the cavity (F_p = M_p = 0), almost no state: the vertical
speed z' + (I_y + L M x_cg) q / (M (x_cg + L)) is fixed whatever the fin does, and only the tail's contact
with the cavity wall changes it: the upper wall (theta above the band (R_c - R)/L) pushes down, the lower up.
So with the cavitator locked there is a design on each wall (the trim's own on its side, a linearisation
0.1 deg into the other wall), and the law rides one of them (:func:`wall_side`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, NamedTuple

from .linalg import lqr_gain
from .nominal import NominalModel
from .parameters import ACTIVE_SPECS, default_field
from .trim import LOCKABLE, level_fin, level_trim, level_trims, linearised


@dataclass(frozen=True)
class ActiveConfig:
    """The monitor's thresholds and the reconfigured law's LQR weights (:data:`~.parameters.ACTIVE_SPECS`)."""

    residual_threshold: float = default_field(ACTIVE_SPECS, "fdi.residual_threshold")
    motion_threshold: float = default_field(ACTIVE_SPECS, "fdi.motion_threshold")
    persistence: float = default_field(ACTIVE_SPECS, "fdi.persistence")
    release_threshold: float = default_field(ACTIVE_SPECS, "fdi.release_threshold")
    weight_depth: float = default_field(ACTIVE_SPECS, "reconfig.weight_depth")
    weight_integral: float = default_field(ACTIVE_SPECS, "reconfig.weight_integral")
    weight_pitch: float = default_field(ACTIVE_SPECS, "reconfig.weight_pitch")
    weight_rates: float = default_field(ACTIVE_SPECS, "reconfig.weight_rates")
    weight_input: float = default_field(ACTIVE_SPECS, "reconfig.weight_input")
    wall_lead: float = default_field(ACTIVE_SPECS, "reconfig.wall_lead")
    wall_band: float = default_field(ACTIVE_SPECS, "reconfig.wall_band")

    @classmethod
    def from_values(cls, v: Mapping[str, Any]) -> "ActiveConfig":
        """From checked flat values named as in :data:`~.parameters.ACTIVE_SPECS`."""
        return cls(*(v[s.name] for s in ACTIVE_SPECS))


#: a servo moving at less than this fraction of the believed rate through a run of detections is slow
SLOW_FRACTION = 0.95


class Monitor(NamedTuple):
    """One actuator's monitor between samples."""

    position: float | None = None        # the position reported at the previous sample
    suspect_since: float | None = None   # start of the run of samples detected and still
    locked: bool = False
    angle: float = 0.0                   # the lock angle, when locked
    residual: float = 0.0
    slow_since: float | None = None      # start of the run of samples detected and moving
    speed: float = 0.0                   # the fastest the servo moved during that run, rad/s
    rate: float = math.inf               # the servo's rate as the monitor has seen it (inf: as believed)


def monitor_update(m: Monitor, position: float, previous_command: float | None, t: float, dt: float,
                   cfg: ActiveConfig, believed_rate: float = math.inf) -> Monitor:
    """The monitor after the sample at t (see the module docstring); ``previous_command`` is None at the first
    sample (nothing to compare with); ``believed_rate`` is the rate limit the law believes in, rad/s."""
    residual = 0.0 if previous_command is None else abs(position - previous_command)
    if m.locked:
        if abs(position - m.angle) > cfg.release_threshold:
            return Monitor(position, residual=residual, rate=m.rate)
        return m._replace(position=position, residual=residual)
    if residual <= cfg.residual_threshold or m.position is None or dt <= 0.0:
        return Monitor(position, residual=residual, rate=m.rate)
    moved = abs(position - m.position)
    if moved <= cfg.motion_threshold * dt:   # detected and still: a lock once it lasts
        since = t if m.suspect_since is None else m.suspect_since
        locked = t - since >= cfg.persistence - 1e-9
        return Monitor(position, since, locked, position if locked else 0.0, residual, rate=m.rate)
    # detected and moving: slow once it lasts without ever reaching the believed rate
    since = t if m.slow_since is None else m.slow_since
    speed = max(m.speed, moved / dt)
    rate = m.rate
    if t - since >= cfg.persistence - 1e-9 and speed < SLOW_FRACTION * min(believed_rate, m.rate):
        rate = speed
    return Monitor(position, None, False, 0.0, residual, since, speed, rate)


class Reconfiguration(NamedTuple):
    """The law for one locked actuator: the trim it regulates to and the LQR gain of the free actuator.

    ``serves`` is "depth" (``gain`` over (z - z_d, theta - theta*, w - w*, q, sigma_z)) or, with the cavitator
    locked, "walls" (``walls``: a "depth" design on the upper and on the lower wall); ``free`` is the free
    actuator's index (0 fin, 1 cavitator); ``feasible`` is the trim's (:class:`~.trim.Trim`), ``reason`` says why
    not."""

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
    """With the fin locked, the first feasible trim (:func:`~.trim.level_trims`' order) whose pitch dynamics are
    stable: the pitch cannot be controlled, so a trim whose pitch mode diverges (on the upper wall, about
    45 /s with the fin at 10-22 deg) cannot be held; else the first stable one (the law clips the cavitator to
    its limit); else :func:`~.trim.level_trim`'s."""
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


class ActiveMemory(NamedTuple):
    """What ftc_active remembers besides the constrained law's memory: the monitors of (fin, cavitator), the
    reconfigured law in use (None in normal mode), its integral state, and the last positions' time."""

    monitors: tuple[Monitor, Monitor] = (Monitor(), Monitor())
    sigma: float = 0.0
    t_prev: float | None = None
    wall: int = 0      # the wall ridden when the cavitator is locked (0 upper, 1 lower)
