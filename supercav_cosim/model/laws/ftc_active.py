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

That is the threshold test (``fdi.test`` = threshold, the default), for ideal servos that report their position
exactly.  For a real servo (lagging, reporting with noise) there is the sequential test (``fdi.test`` = cusum,
:func:`sequential_update`): a CUSUM on the residual against the law's servo model, whose threshold follows from a
stated false-alarm rate, and isolation of a lock and of a slow servo from what the reported position did after
the alarm (docs/MODEL.md, "Fault detection under noise").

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
from dataclasses import replace
from typing import Any, Mapping, NamedTuple

from ..actuators import saturation
from ..level_flight import free_trim
from ..nominal import with_planing
from ..parameters import ACTIVE_SPECS, ACTUATORS, ADAPTATION_SPECS, FDI_TESTS
from ..reference import RefSample
from .active_config import ActiveConfig
from .ftc_constrained import ConstrainedFTC, FilterMemory, constrained_ftc_control, optional_float
from .law import ActuatorLimits, ControlSample, disturbance_estimate, measured_state
from .monitor import Monitor, monitor_update, sequential_update
from .reconfiguration import Reconfiguration, probe_command, reconfiguration, reconfigured_command, wall_side


def expected_positions(f: FilterMemory) -> tuple:
    """Where healthy servos report they are at this sample: the commands issued at the previous one (ideal
    servos), or where the law's servo model had them then; (None, None) at the first sample."""
    if f.t_prev is None:
        return None, None
    return f.command if f.servo is None else (f.servo[0][0], f.servo[1][0])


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
        # the model the reconfigured law is designed on: the nominal one, with reconfig.planing_model's reading
        self._design_model = with_planing(self.config.model, self.config.own.planing_model)


    def reconfiguration(self, locked: int, angle: float) -> Reconfiguration:
        """The law with actuator ``locked`` (0 fin, 1 cavitator) at ``angle``, designed once."""
        key = (locked, angle)
        if key not in self._designs:
            cfg = self.config
            self._designs[key] = reconfiguration(ACTUATORS[locked], angle, self._design_model,
                                                 cfg.limits.u_max[1 - locked], cfg.own)
        return self._designs[key]

    def sample(self, measured, ref: RefSample, t: float) -> tuple[ControlSample, ActiveMemory]:
        """The monitors on the reported positions, then the constrained law's sample or, with one actuator locked,
        the reconfigured law; and the monitors' memory after the sample."""
        cfg, mem, f = self.config, self.active, self.filter
        x, d = measured_state(measured), disturbance_estimate(measured)
        positions = (measured.delta_f_meas, measured.delta_c_meas)
        dt = 0.0 if mem.t_prev is None else t - mem.t_prev
        if cfg.own.test == FDI_TESTS["cusum"]:
            monitors, f, limits = self._sequential(positions, f, t)
            sample = constrained_ftc_control(x, ref, cfg.model, cfg.gains, self.rho_hat, f, limits, t, d)
        else:
            monitors, f, limits, sample = self._threshold(positions, f, x, ref, t, d, dt)
        locked = [i for i, m in enumerate(monitors) if m.locked]
        new = ActiveMemory(monitors, mem.sigma if locked else 0.0, t)
        if not locked:
            return sample, new
        if len(locked) == 2 or f.t_prev is None:  # nothing left to steer with: hold the commands
            return sample._replace(u=f.command, u_law=f.command, chi1=(0.0, 0.0), chi2=(0.0, 0.0)), new
        return self._reconfigured(sample, x, ref, f, limits, locked[0], monitors, new, dt)

    def _threshold(self, positions: tuple[float, float], f: FilterMemory, x: tuple, ref: RefSample, t: float,
                   d: tuple[float, float], dt: float):
        """The threshold test's monitors (:func:`monitor_update`, against the servo model's position when the law
        has one), the filter memory, the limits with the rates seen, and the constrained law's sample with them."""
        cfg, mem = self.config, self.active
        sample = constrained_ftc_control(x, ref, cfg.model, cfg.gains, self.rho_hat, f, cfg.limits, t, d)
        previous = expected_positions(f)
        monitors = tuple(monitor_update(m, positions[i], previous[i], t, dt, cfg.own, cfg.limits.rate[i])
                         for i, m in enumerate(mem.monitors))
        limits = self._seen_limits(monitors)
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
        return monitors, f, limits, sample

    def _seen_limits(self, monitors: tuple[Monitor, Monitor]) -> ActuatorLimits:
        """The limits the law believes in, with the rates the monitors have seen."""
        limits = self.config.limits
        return replace(limits, rate=tuple(min(r, m.rate) for r, m in zip(limits.rate, monitors)))

    def _sequential(self, positions: tuple[float, float], f: FilterMemory,
                    t: float) -> tuple[tuple[Monitor, Monitor], FilterMemory, ActuatorLimits]:
        """The sequential test's monitors (:func:`sequential_update`) on the reported positions against the servo
        model (the command issued before, with ideal servos), the filter memory with the model started again
        from the reported position where the test says so (a lock, its release, a slow servo), and the limits with
        the rates seen.  A servo seen slow: the command starts again from its position too."""
        cfg, mem = self.config, self.active
        expected = expected_positions(f)
        ideal = f.servo is None or f.t_prev is None
        lag = (0.0, 0.0) if ideal else tuple(abs(u - p) for u, p in zip(f.command, expected))
        updates = [sequential_update(m, positions[i], expected[i], t, cfg.own, cfg.limits.rate[i], lag[i])
                   for i, m in enumerate(mem.monitors)]
        monitors = (updates[0][0], updates[1][0])
        if f.t_prev is not None and any(again for _, again in updates):
            command, servo = list(f.command), None if f.servo is None else list(f.servo)
            for i, (m, again) in enumerate(updates):
                if again and servo is not None:
                    servo[i] = (positions[i], 0.0)
                if m.rate != mem.monitors[i].rate:
                    command[i] = positions[i]
            f = f._replace(command=tuple(command), servo=None if servo is None else tuple(servo))
        return monitors, f, self._seen_limits(monitors)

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
            model = self._design_model
            self._free_trim = free_trim(model.vehicle, model.planing_model)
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
                      cavitator_locked=cav.locked, fin_alarm=self._alarm(fin), cavitator_alarm=self._alarm(cav),
                      fin_slow=fin.slow, cavitator_slow=cav.slow)
        return values

    def _alarm(self, m: Monitor) -> bool:
        """The monitor's test has fired: the residual above its threshold (threshold), or from the CUSUM's alarm
        to the end of its isolation window (cusum); a locked actuator stays alarmed."""
        own = self.config.own
        if own.test == FDI_TESTS["cusum"]:
            return m.locked or m.alarm_since is not None
        return m.locked or m.residual > own.residual_threshold

    def servo_positions(self, sample: tuple[ControlSample, ActiveMemory]) -> tuple[float, float] | None:
        return super().servo_positions(sample[0])

    def planing_model(self, sample: tuple[ControlSample, ActiveMemory]) -> str | None:
        """While one actuator is locked, the reconfigured law's design model's planing reading."""
        if sum(m.locked for m in sample[1].monitors) != 1:
            return None
        return self._design_model.planing_model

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
            self.filter = FilterMemory(control.u, t, (0.0, 0.0), (0.0, 0.0), control.servo)
        elif locked:
            self.active = active
            self.filter = FilterMemory(control.u, t, (0.0, 0.0), (0.0, 0.0), control.servo)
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
                                 float(m[7]), *(float(v) for v in m[8:10]), *(opt(v) for v in m[10:11]),
                                 *(float(v) for v in m[11:14]), *(int(v) for v in m[14:15]),
                                 *(float(v) for v in m[15:16])) for m in a["monitors"])
        if len(monitors) != 2:
            raise ValueError(f"expected 2 actuator monitors, got {len(monitors)}")
        self.active = ActiveMemory(monitors, float(a["sigma"]), opt(a["t_prev"]), int(a["wall"]))
