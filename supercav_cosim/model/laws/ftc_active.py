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
(:func:`~..level_flight.level_trim`, on the controller's nominal model) gives the pitch theta*, the body-z velocity w*
and the free actuator's deflection u*; the full model (1)-(15) with the nominal parameters is linearised there
(central differences) and the free actuator is given the LQR state feedback with integral action on depth,

    u = u* - K (z - z_d, theta - theta*, w - w*, q, sigma),  sigma' = z - z_d,

K = R^-1 B' P from the Riccati equation (:func:`~..linalg.lqr_gain`).  With the cavitator locked the fin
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
from dataclasses import dataclass, field
from typing import Any, Mapping, NamedTuple

from ..actuators import saturation
from ..level_flight import LOCKABLE, free_trim, level_fin, level_trim, level_trims, linearised
from ..linalg import lqr_gain
from ..nominal import NominalModel
from ..parameters import ACTIVE_SPECS, ACTUATORS, ADAPTATION_SPECS, default_field
from ..reference import RefSample
from .adaptation import AdaptationBounds
from .ftc_constrained import ConstrainedFTC, FilterMemory, constrained_ftc_control, optional_float
from .law import ActuatorLimits, ControlSample, disturbance_estimate, measured_state


@dataclass(frozen=True)
class ActiveConfig:
    """The monitor's thresholds and the reconfigured law's LQR weights (:data:`~..parameters.ACTIVE_SPECS`)."""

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
    #: the constrained law's robust adaptation (ftc_active is that law plus its monitor)
    adaptation: AdaptationBounds = field(default_factory=AdaptationBounds)

    @classmethod
    def from_values(cls, v: Mapping[str, Any]) -> "ActiveConfig":
        """From checked flat values named as in :data:`~.parameters.ACTIVE_SPECS` and ``ADAPTATION_SPECS``."""
        return cls(*(v[s.name] for s in ACTIVE_SPECS), adaptation=AdaptationBounds.from_values(v))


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


class ActiveMemory(NamedTuple):
    """What ftc_active remembers besides the constrained law's memory: the monitors of (fin, cavitator), the
    reconfigured law in use (None in normal mode), its integral state, and the last positions' time."""

    monitors: tuple[Monitor, Monitor] = (Monitor(), Monitor())
    sigma: float = 0.0
    t_prev: float | None = None
    wall: int = 0      # the wall ridden when the cavitator is locked (0 upper, 1 lower)


class ActiveFTC(ConstrainedFTC):
    """ftc_active: ftc_constrained plus, at each sample, the monitors on the servos' reported positions
    (``delta_f_meas``, ``delta_c_meas``) and, with one actuator isolated as locked, the reconfigured law on the
    other (the module docstring).  Its memory: the constrained law's, the monitors' (:class:`ActiveMemory`), and the
    designs made so far."""

    name = "ftc_active"
    PARAMETERS = ADAPTATION_SPECS + ACTIVE_SPECS
    #: it is ftc_constrained plus its monitor: a scenario's [controller.ftc_constrained] first, then its own table
    SCENARIO_TABLES = ("ftc_constrained", "ftc_active")

    @classmethod
    def own_config(cls, values: Mapping[str, Any]) -> ActiveConfig:
        return ActiveConfig.from_values(values)

    def reset(self) -> None:
        super().reset()
        self.active = ActiveMemory()
        self._designs: dict[tuple[int, float], Reconfiguration] = {}
        self._free_trim: tuple[float, float] | None = None

    def reconfiguration(self, locked: int, angle: float) -> Reconfiguration:
        """The law with actuator ``locked`` (0 fin, 1 cavitator) at ``angle``, designed once."""
        key = (locked, angle)
        if key not in self._designs:
            cfg = self.config
            self._designs[key] = reconfiguration(ACTUATORS[locked], angle, cfg.model, cfg.limits.u_max[1 - locked],
                                                 cfg.own)
        return self._designs[key]

    def sample(self, measured, ref: RefSample, t: float) -> tuple[ControlSample, ActiveMemory]:
        """The monitors on the reported positions, then the constrained law's sample or, with one actuator locked,
        the reconfigured law; and the monitors' memory after the sample."""
        cfg, mem, f = self.config, self.active, self.filter
        x, d = measured_state(measured), disturbance_estimate(measured)
        positions = (measured.delta_f_meas, measured.delta_c_meas)
        sample = constrained_ftc_control(x, ref, cfg.model, cfg.gains, self.rho_hat, f, cfg.limits, t, d)
        dt = 0.0 if mem.t_prev is None else t - mem.t_prev
        previous = f.command if f.t_prev is not None else (None, None)
        monitors = tuple(monitor_update(m, positions[i], previous[i], t, dt, cfg.own, cfg.limits.rate[i])
                         for i, m in enumerate(mem.monitors))
        locked = [i for i, m in enumerate(monitors) if m.locked]
        new = ActiveMemory(monitors, mem.sigma if locked else 0.0, t)
        limits = ActuatorLimits(cfg.limits.u_max, tuple(min(r, m.rate) for r, m in zip(cfg.limits.rate, monitors)))
        if limits != cfg.limits:
            # a servo seen slower than believed: the constrained law with the rate seen; at the sample it is seen,
            # the command filter starts again from the position that servo reports, not from the command it had
            # not reached (the fin at 80-92 deg/s against 200 believed then had the law limit-cycle, 3.5-5.2 m of
            # depth error, where the same law told the rate from the start holds 3 mm).  Only then: from the
            # position at every sample, the command would never be more than one step from it and a lock that
            # followed would raise no residual
            seen_now = [m.rate != old.rate for m, old in zip(monitors, mem.monitors)]
            if any(seen_now) and f.t_prev is not None:
                f = f._replace(command=tuple(positions[i] if seen_now[i] else f.command[i] for i in range(2)))
            sample = constrained_ftc_control(x, ref, cfg.model, cfg.gains, self.rho_hat, f, limits, t, d)
        if not locked:
            return sample, new
        if len(locked) == 2 or f.t_prev is None:  # nothing left to steer with: hold the commands
            return sample._replace(u=f.command, u_law=f.command, chi1=(0.0, 0.0), chi2=(0.0, 0.0)), new
        return self._reconfigured(sample, x, ref, f, limits, locked[0], monitors, new, dt)

    def _reconfigured(self, sample: ControlSample, x: tuple, ref: RefSample, f: FilterMemory, limits: ActuatorLimits,
                      i: int, monitors: tuple[Monitor, Monitor], new: ActiveMemory,
                      dt: float) -> tuple[ControlSample, ActiveMemory]:
        """With actuator ``i`` isolated as locked: the free one on the reconfigured law, the locked one asked for a
        position it shows it can reach when it moves again, both within the limits."""
        cfg, mem = self.config, self.active
        rc = self.reconfiguration(i, monitors[i].angle)
        was_locked = any(m.locked for m in mem.monitors)
        sigma, wall = new.sigma, mem.wall
        if rc.serves == "walls":
            # at the isolation, the wall of the trim's side; then the one the depth needs.  One depth integral
            # for both walls: restarted at each change of wall (nine a second while the tail crosses the cavity),
            # it never removed the mean of the bounce (the cavitator held from 6 s: z - z_d -4.3 to +5.4 cm, mean +1.1)
            start = mem.wall if was_locked else (0 if rc.theta >= 0.0 else 1)
            wall = wall_side(x, ref.x1d[0], start, cfg.own, cfg.model.vehicle.V, cfg.model.vehicle.planing_threshold)
        new = new._replace(sigma=sigma, wall=wall)
        u_law = [0.0, 0.0]
        u_law[1 - i] = reconfigured_command(rc, x, ref.x1d[0], sigma, wall)
        if self._free_trim is None:
            self._free_trim = free_trim(cfg.model.vehicle, cfg.model.planing_model)
        u_law[i] = probe_command(self._free_trim[i], monitors[i].angle, cfg.own.release_threshold)
        u = []
        for j in range(2):
            target = saturation(u_law[j], limits.u_max[j])
            move = limits.rate[j] * dt if limits.rate[j] < math.inf else math.inf
            u.append(f.command[j] + max(-move, min(move, target - f.command[j])))
        return sample._replace(u=tuple(u), u_law=tuple(u_law), chi1=(0.0, 0.0), chi2=(0.0, 0.0)), new

    def outputs(self, sample: tuple[ControlSample, ActiveMemory], t: float) -> dict:
        control, active = sample
        fin, cav = active.monitors
        values = super().outputs(control, t)
        values.update(fin_residual=fin.residual, cavitator_residual=cav.residual, fin_locked=fin.locked,
                      cavitator_locked=cav.locked)
        return values

    def advance(self, sample: tuple[ControlSample, ActiveMemory], measured, ref: RefSample, t: float,
                h: float) -> None:
        control, active = sample
        locked = [i for i, m in enumerate(active.monitors) if m.locked]
        if len(locked) == 1:
            # reconfigured: the adaptation rests, the filter continues from the command issued, sigma (the integral
            # of z - z_d) integrates while the free actuator is within its magnitude limit (no wind-up)
            free = 1 - locked[0]
            sigma = active.sigma
            if abs(control.u_law[free]) < self.config.limits.u_max[free]:
                sigma += h * (measured.z - ref.x1d[0])
            self.active = active._replace(sigma=sigma)
            self.filter = FilterMemory(control.u, t, (0.0, 0.0), (0.0, 0.0))
        elif locked:
            self.active = active
            self.filter = FilterMemory(control.u, t, (0.0, 0.0), (0.0, 0.0))
        else:
            self.active = active
            super().advance(control, measured, ref, t, h)

    def state(self) -> dict:
        a = self.active
        return {**super().state(), "active": {"monitors": [list(m) for m in a.monitors], "sigma": a.sigma,
                                              "t_prev": a.t_prev, "wall": a.wall}}

    def restore(self, state: Mapping[str, Any]) -> None:
        super().restore(state)
        a = state["active"]
        opt = optional_float
        monitors = tuple(Monitor(opt(m[0]), opt(m[1]), bool(m[2]), float(m[3]), float(m[4]), opt(m[5]), float(m[6]),
                                 float(m[7])) for m in a["monitors"])
        if len(monitors) != 2:
            raise ValueError(f"expected 2 actuator monitors, got {len(monitors)}")
        self.active = ActiveMemory(monitors, float(a["sigma"]), opt(a["t_prev"]), int(a["wall"]))
