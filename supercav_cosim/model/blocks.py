"""The blocks of the loop (plant, sensor block, controller, actuator/fault block) behind one interface.

A block is what an FMU, the monolithic engine and the scenario loader all see:

* declarations: ``PARAMETERS`` (:class:`~.specs.ParameterSpec`, from :mod:`.parameters`), ``INPUTS`` and
  ``OUTPUTS`` (:class:`~.specs.SignalSpec`), ``SAMPLED``, ``FEEDTHROUGH`` and ``PASSTHROUGH``;
* ``Block.configure(values)``: the frozen configuration from flat parameter values (FMU names), every value
  checked, missing ones at their declared defaults; :class:`~.specs.ParameterError` names a bad one;
* an instance ``Block(config, start_time)`` holds the block's memory (the plant's state, the adaptive
  estimate, the actuator positions), starting from the configured initial values;
* ``outputs(inputs, t)``: the outputs at time t from the memory and the inputs (a tuple, in ``INPUTS``
  order), in ``OUTPUTS`` order; it changes nothing;
* ``advance(inputs, t, h)``: the memory from t to t + h with the inputs held over the step (zero-order
  hold).  A *sampled* block (``SAMPLED``) takes its sample at t there: its outputs over [t, t + h) are
  ``outputs(inputs, t)``.  A continuous block's outputs after the step are ``outputs(inputs, t + h)``;
* ``state()`` / ``restore(state)``: the memory as JSON-able data and back.

The sampled blocks remember the last sample they computed, so ``outputs`` followed by ``advance`` with the
same inputs tuple (the same object: tuples cannot change) and time evaluates the control law (or the fault
model) once; the result is the same as evaluating it twice.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Mapping

from .active import (
    ActiveConfig,
    ActiveMemory,
    Monitor,
    Reconfiguration,
    monitor_update,
    probe_command,
    reconfiguration,
    reconfigured_command,
    wall_side,
)
from .control import (
    ActuatorLimits,
    ControlGains,
    ControlSample,
    FilterMemory,
    adaptive_ftc_control,
    adaptive_gain,
    advance_adaptation,
    advance_filter_memory,
    backstepping_control,
    constrained_ftc_control,
)
from .faults import ActuatorFaults, ActuatorState, actuator_output, saturation, window_times
from .nominal import NominalModel
from .parameters import (
    ACTIVE_SPECS,
    ACTUATOR_SPECS,
    ACTUATORS,
    ENVELOPE_SPECS,
    GAIN_SPECS,
    LIMIT_SPECS,
    NOMINAL_OPTION_SPECS,
    PLANT_OPTION_SPECS,
    REFERENCE_SPECS,
    SENSOR_SIGNALS,
    VEHICLE_SPECS,
    sensor_fault_specs,
)
from .plant import Envelope, State, plant_outputs, rk4_step_in_envelope
from .reference import (
    ReferenceConfig,
    RefSample,
    ShapedReference,
    external_sample,
    reference_sample,
    shaped_sample,
    shaping_advance,
    shaping_start,
)
from .sensors import SensorState, SignalFaults, sensor_output
from .specs import ParameterSpec, SignalSpec, checked_values, prefixed, spec_table, unprefixed
from .trim import free_trim
from .vehicle import VehicleParams


class Block:
    """Base of the blocks (see the module docstring for the interface)."""

    PARAMETERS: ClassVar[list[ParameterSpec]] = []
    INPUTS: ClassVar[list[SignalSpec]] = []
    OUTPUTS: ClassVar[list[SignalSpec]] = []
    #: a sampled (zero-order-hold) block computes its outputs at the start of a step and holds them
    SAMPLED: ClassVar[bool] = False
    #: outputs that depend directly on inputs: output name -> input names
    FEEDTHROUGH: ClassVar[dict[str, list[str]]] = {}
    #: outputs that equal an input when the block does nothing (a fault-free sensor): output -> input
    PASSTHROUGH: ClassVar[dict[str, str]] = {}

    def __init__(self, config: Any, start_time: float = 0.0):
        self.config = config
        self.start_time = start_time
        self.reset()

    @classmethod
    def table(cls) -> dict[str, ParameterSpec]:
        """The parameters by name."""
        return spec_table(cls.PARAMETERS)

    @classmethod
    def configure(cls, values: Mapping[str, Any]) -> Any:
        """The block's configuration from flat parameter values (raises ParameterError)."""
        raise NotImplementedError

    @classmethod
    def from_values(cls, values: Mapping[str, Any], start_time: float = 0.0) -> "Block":
        """A block configured from flat parameter values, at its initial memory."""
        return cls(cls.configure(values), start_time)

    def reset(self) -> None:
        """Back to the configured initial memory."""
        raise NotImplementedError

    def _sample(self, inputs: tuple, t: float) -> Any:
        """A sampled block's sample at t, computed by ``_compute_sample`` once for the same inputs tuple and
        time (``outputs`` then ``advance``); ``self._last = None`` forgets it when the memory changes."""
        last = self._last
        if last is None or last[0] is not inputs or last[1] != t:
            last = self._last = (inputs, t, self._compute_sample(inputs, t))
        return last[2]

    def _compute_sample(self, inputs: tuple, t: float) -> Any:
        raise NotImplementedError

    def outputs(self, inputs: tuple, t: float) -> tuple:
        raise NotImplementedError

    def advance(self, inputs: tuple, t: float, h: float) -> None:
        raise NotImplementedError

    def state(self) -> dict:
        raise NotImplementedError

    def restore(self, state: Mapping[str, Any]) -> None:
        raise NotImplementedError


# ---------------------------------------------------------------------------------------------
# Plant: the full nonlinear model (1)-(15)
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PlantConfig:
    """Everything the plant block is parameterised by."""

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    planing_model: str = "paper"
    substeps: int = 1
    initial: State = State(0.0, 0.0, 0.0, 0.0)
    envelope: Envelope = field(default_factory=Envelope)


class PlantBlock(Block):
    """The vehicle: inputs delta_f, delta_c (held over each step); outputs the state and diagnostics.

    Continuous: the outputs at t are those of the state at t and the current input (alpha_c and alpha_f
    depend on the input: direct feedthrough).  ``advance`` integrates (1)-(15) with RK4 and raises
    :class:`~.specs.EnvelopeError` when the vehicle leaves the model's envelope.
    """

    PARAMETERS = VEHICLE_SPECS + PLANT_OPTION_SPECS + ENVELOPE_SPECS
    INPUTS = [
        # no bounds: the model takes any finite deflection (the paper's own first command is 114 deg of fin);
        # the actuator block's u_max is where limits live
        SignalSpec("delta_f", "Fin deflection delta_f reaching the vehicle (Eq 15)", "rad"),
        SignalSpec("delta_c", "Cavitator deflection delta_c reaching the vehicle (Eq 7)", "rad"),
    ]
    OUTPUTS = [
        SignalSpec("z", "Depth z, positive down (Eq 1)", "m"),
        SignalSpec("theta", "Pitch angle theta (Eq 1)", "rad"),
        SignalSpec("w", "Body-z velocity w (Eq 2)", "m/s"),
        SignalSpec("q", "Pitch rate q (Eq 2)", "rad/s"),
        SignalSpec("alpha_c", "Cavitator angle of attack (Eq 7), from the state and the current input", "rad"),
        SignalSpec("alpha_f", "Fin angle of attack (Eq 15), from the state and the current input", "rad"),
        SignalSpec("F_plane", "Planing force on the body z axis (Eq 9, selected reading)", "N"),
        SignalSpec("M_plane", "Planing moment about the cavitator (Eq 9, selected reading)", "N.m"),
        SignalSpec("planing_contact", "True while the tail touches the cavity wall (Eqs 10, 13)", kind=bool,
                   start=False),
    ]
    FEEDTHROUGH = {"alpha_c": ["delta_c"], "alpha_f": ["delta_f"]}

    @classmethod
    def configure(cls, values: Mapping[str, Any]) -> PlantConfig:
        table = cls.table()
        v = checked_values(table, values)
        vehicle = VehicleParams.from_values({s.name: v[s.name] for s in VEHICLE_SPECS})
        return PlantConfig(vehicle=vehicle, planing_model=table["planing_model"].choice_name(v["planing_model"]),
                           substeps=v["substeps"], initial=State(v["z0"], v["theta0"], v["w0"], v["q0"]),
                           envelope=Envelope(v["envelope.immersion_ratio"], v["envelope.attack_angle_max"]))

    def reset(self) -> None:
        self.x = self.config.initial

    def outputs(self, inputs: tuple, t: float) -> tuple:
        c = self.config
        return self.x + plant_outputs(self.x, inputs[0], inputs[1], c.vehicle, c.planing_model)

    def advance(self, inputs: tuple, t: float, h: float) -> None:
        c = self.config
        self.x = rk4_step_in_envelope(self.x, inputs[0], inputs[1], t, h, c.substeps, c.vehicle, c.planing_model,
                                      c.envelope)

    def state(self) -> dict:
        return {"x": list(self.x)}

    def restore(self, state: Mapping[str, Any]) -> None:
        self.x = State(*(float(v) for v in state["x"]))


# ---------------------------------------------------------------------------------------------
# Controller: (23) + (31) + (32), or (23) + (25), or the constrained FTC
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ControllerConfig:
    """Everything the controller block is parameterised by."""

    law: str = "ftc"
    gains: ControlGains = field(default_factory=ControlGains)
    model: NominalModel = field(default_factory=NominalModel)
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    limits: ActuatorLimits = field(default_factory=ActuatorLimits)
    active: ActiveConfig = field(default_factory=ActiveConfig)

    def reference_at(self, t: float) -> RefSample:
        """The built-in reference at t (the nominal V sets the pitch reference of depth profiles)."""
        return reference_sample(self.reference, t, self.model.vehicle.V)

    def sample(self, x: tuple, ref: RefSample, rho_hat: tuple[float, float], memory: FilterMemory,
               t: float) -> ControlSample:
        """The selected law at state x, reference ref, current rho_hat and (constrained law) filter memory."""
        if self.law == "ftc":
            return adaptive_ftc_control(x, ref, self.model, self.gains, rho_hat)
        if self.law in ("ftc_constrained", "ftc_active"):
            return constrained_ftc_control(x, ref, self.model, self.gains, rho_hat, memory, self.limits, t)
        return backstepping_control(x, ref, self.model, self.gains)

    def advance(self, rho_hat: tuple[float, float], memory: FilterMemory, sample: ControlSample, t: float,
                h: float, t_start: float = 0.0) -> tuple[tuple[float, float], FilterMemory]:
        """(rho_hat, filter memory) at t + h.  The conventional law has no adaptation (rho_hat stays as it is);
        only the constrained law has a filter memory; its update (32) is driven by v2 = e2 - chi2."""
        if self.law == "ftc":
            return advance_adaptation(rho_hat, sample.e2, t, h, self.gains, t_start), memory
        if self.law in ("ftc_constrained", "ftc_active"):
            return (advance_adaptation(rho_hat, sample.v2, t, h, self.gains, t_start),
                    advance_filter_memory(sample, t, h, self.model, self.gains))
        return rho_hat, memory


_EXTERNAL = "(reference.kind = external)"


class ControllerBlock(Block):
    """Sampled controller: at the start of each step it reads the states and the reference, computes u and
    holds it over the step (zero-order hold); rho_hat of (32) is integrated over the step."""

    PARAMETERS = (GAIN_SPECS + ACTIVE_SPECS
                  + prefixed("limits", prefixed("fin", LIMIT_SPECS, what="Fin: ")
                             + prefixed("cavitator", LIMIT_SPECS, what="Cavitator: "))
                  + prefixed("nominal", VEHICLE_SPECS + NOMINAL_OPTION_SPECS, what="Nominal model: ")
                  + prefixed("reference", REFERENCE_SPECS, what="Reference: "))
    INPUTS = [
        SignalSpec("z", "Measured depth z", "m"),
        SignalSpec("theta", "Measured pitch angle theta", "rad"),
        SignalSpec("w", "Measured body-z velocity w", "m/s"),
        SignalSpec("q", "Measured pitch rate q", "rad/s"),
        SignalSpec("z_ref", f"External reference z_d {_EXTERNAL}", "m"),
        SignalSpec("theta_ref", f"External reference theta_d {_EXTERNAL}", "rad"),
        SignalSpec("w_ref", f"External reference w_d {_EXTERNAL}", "m/s"),
        SignalSpec("q_ref", f"External reference q_d {_EXTERNAL}", "rad/s"),
        SignalSpec("z_ref_dot", f"External reference dz_d/dt {_EXTERNAL}", "m/s"),
        SignalSpec("theta_ref_dot", f"External reference dtheta_d/dt {_EXTERNAL}", "rad/s"),
        SignalSpec("z_ref_ddot", f"External reference d2z_d/dt2 {_EXTERNAL}", "m/s2"),
        SignalSpec("theta_ref_ddot", f"External reference d2theta_d/dt2 {_EXTERNAL}", "rad/s2"),
        SignalSpec("w_ref_dot", f"External reference dw_d/dt {_EXTERNAL}", "m/s2"),
        SignalSpec("q_ref_dot", f"External reference dq_d/dt {_EXTERNAL}", "rad/s2"),
        SignalSpec("delta_f_meas", "Fin position the servo reports, from the previous sample (ftc_active's monitor; "
                   "unused by the other laws)", "rad"),
        SignalSpec("delta_c_meas", "Cavitator position the servo reports, from the previous sample (ftc_active's "
                   "monitor; unused by the other laws)", "rad"),
    ]
    OUTPUTS = [
        SignalSpec("delta_f_cmd", "Commanded fin deflection u_1 (Eq 25 or 31), held over the step", "rad"),
        SignalSpec("delta_c_cmd", "Commanded cavitator deflection u_2 (Eq 25 or 31), held over the step", "rad"),
        SignalSpec("rho_hat_1", "Estimated uncertainty bound rho_hat_1 at the sample (Eq 32)", "m/s2"),
        SignalSpec("rho_hat_2", "Estimated uncertainty bound rho_hat_2 at the sample (Eq 32)", "rad/s2"),
        SignalSpec("epsilon", "Adaptive gain epsilon(t) at the sample (Eq 32)", "1/s"),
        SignalSpec("e1_1", "Virtual tracking error e1 = z - z_d (Eq 21)", "m"),
        SignalSpec("e1_2", "Virtual tracking error e1 = theta - theta_d (Eq 21)", "rad"),
        SignalSpec("e2_1", "Virtual tracking error e2 = w - w_d - xi_1 (Eq 21)", "m/s"),
        SignalSpec("e2_2", "Virtual tracking error e2 = q - q_d - xi_2 (Eq 21)", "rad/s"),
        SignalSpec("z_d", "Depth reference in use at the sample", "m"),
        SignalSpec("theta_d", "Pitch reference in use at the sample", "rad"),
        SignalSpec("w_d", "Body-z velocity reference in use at the sample", "m/s"),
        SignalSpec("q_d", "Pitch-rate reference in use at the sample", "rad/s"),
        SignalSpec("delta_f_law", "Fin command u_1 of the law before the command filter (ftc_constrained; "
                   "delta_f_cmd for the other laws)", "rad"),
        SignalSpec("delta_c_law", "Cavitator command u_2 of the law before the command filter (ftc_constrained; "
                   "delta_c_cmd for the other laws)", "rad"),
        SignalSpec("chi1_1", "Compensation state chi1 of the depth error at the sample (ftc_constrained; 0 "
                   "otherwise)", "m"),
        SignalSpec("chi1_2", "Compensation state chi1 of the pitch error at the sample (ftc_constrained; 0 "
                   "otherwise)", "rad"),
        SignalSpec("chi2_1", "Compensation state chi2 of e2_1 at the sample (ftc_constrained; 0 otherwise)", "m/s"),
        SignalSpec("chi2_2", "Compensation state chi2 of e2_2 at the sample (ftc_constrained; 0 otherwise)",
                   "rad/s"),
        SignalSpec("fin_residual", "ftc_active: |reported fin position - previous fin command| at the sample (0 "
                   "for the other laws)", "rad"),
        SignalSpec("cavitator_residual", "ftc_active: |reported cavitator position - previous cavitator command| at "
                   "the sample (0 for the other laws)", "rad"),
        SignalSpec("fin_locked", "ftc_active: the fin is isolated as locked and the law reconfigured (false for the "
                   "other laws)", kind=bool, start=False),
        SignalSpec("cavitator_locked", "ftc_active: the cavitator is isolated as locked and the law reconfigured "
                   "(false for the other laws)", kind=bool, start=False),
    ]
    SAMPLED = True

    @classmethod
    def configure(cls, values: Mapping[str, Any]) -> ControllerConfig:
        table = cls.table()
        v = checked_values(table, values)
        nominal = unprefixed("nominal", v)
        planing = table["nominal.planing_model"].choice_name(nominal.pop("planing_model"))
        return ControllerConfig(law=table["law"].choice_name(v["law"]), gains=ControlGains.from_values(v),
                                model=NominalModel(VehicleParams.from_values(nominal), planing),
                                reference=ReferenceConfig.from_values(unprefixed("reference", v)),
                                limits=ActuatorLimits.from_values(v), active=ActiveConfig.from_values(v))

    def reset(self) -> None:
        self.rho_hat = self.config.gains.rho_hat0
        self.filter = FilterMemory()
        self.active = ActiveMemory()
        self.shaping: ShapedReference | None = None
        self._designs: dict[tuple[int, float], Reconfiguration] = {}
        self._free_trim: tuple[float, float] | None = None
        self._last: tuple | None = None

    def reconfiguration(self, locked: int, angle: float) -> Reconfiguration:
        """ftc_active's law with actuator ``locked`` (0 fin, 1 cavitator) at ``angle``, designed once."""
        key = (locked, angle)
        if key not in self._designs:
            cfg = self.config
            self._designs[key] = reconfiguration(ACTUATORS[locked], angle, cfg.model, cfg.limits.u_max[1 - locked],
                                                 cfg.active)
        return self._designs[key]

    def _shaping(self, inputs: tuple, raw: RefSample) -> ShapedReference:
        if self.shaping is not None:
            return self.shaping
        return shaping_start(inputs[:4], raw, self.config.model.vehicle.V)

    def _reference(self, inputs: tuple, t: float) -> tuple[RefSample, RefSample]:
        """(the reference as given, the reference the law tracks: the prefilter's when it has one)."""
        cfg = self.config
        raw = external_sample(*inputs[4:14]) if cfg.reference.kind == "external" else cfg.reference_at(t)
        omega = cfg.gains.prefilter_bandwidth
        if omega == math.inf:
            return raw, raw
        return raw, shaped_sample(self._shaping(inputs, raw), raw, omega, cfg.model.vehicle.V)

    def _compute_sample(self, inputs: tuple, t: float):
        cfg = self.config
        _, ref = self._reference(inputs, t)
        sample = cfg.sample(inputs[:4], ref, self.rho_hat, self.filter, t)
        if cfg.law != "ftc_active":
            return sample, ref, self.active
        return self._active_sample(sample, inputs, ref, t)

    def _active_sample(self, sample: ControlSample, inputs: tuple, ref: RefSample, t: float):
        """ftc_active at t: the monitors on the reported positions, then the constrained law's ``sample`` or, with
        one actuator locked, the reconfigured law (model/active.py)."""
        cfg, mem, f = self.config, self.active, self.filter
        dt = 0.0 if mem.t_prev is None else t - mem.t_prev
        previous = f.command if f.t_prev is not None else (None, None)
        monitors = tuple(monitor_update(m, inputs[14 + i], previous[i], t, dt, cfg.active, cfg.limits.rate[i])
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
                f = f._replace(command=tuple(inputs[14 + i] if seen_now[i] else f.command[i] for i in range(2)))
            sample = constrained_ftc_control(inputs[:4], ref, cfg.model, cfg.gains, self.rho_hat, f, limits, t)
        if not locked:
            return sample, ref, new
        if len(locked) == 2 or f.t_prev is None:  # nothing left to steer with: hold the commands
            return sample._replace(u=f.command, u_law=f.command, chi1=(0.0, 0.0), chi2=(0.0, 0.0)), ref, new
        i = locked[0]
        rc = self.reconfiguration(i, monitors[i].angle)
        was_locked = any(m.locked for m in mem.monitors)
        sigma, wall = new.sigma, mem.wall
        if rc.serves == "walls":
            # at the isolation, the wall of the trim's side; then the one the depth needs.  One depth integral
            # for both walls: restarted at each change of wall (nine a second while the tail crosses the cavity),
            # it never removed the mean of the bounce (the cavitator held from 6 s: z - z_d -4.3 to +5.4 cm, mean +1.1)
            start = mem.wall if was_locked else (0 if rc.theta >= 0.0 else 1)
            wall = wall_side(inputs[:4], ref.x1d[0], start, cfg.active, cfg.model.vehicle.V,
                             cfg.model.vehicle.planing_threshold)
        new = new._replace(sigma=sigma, wall=wall)
        u_law = [0.0, 0.0]
        u_law[1 - i] = reconfigured_command(rc, inputs[:4], ref.x1d[0], sigma, wall)
        # the locked actuator is asked for a position it shows it can reach when it moves again
        if self._free_trim is None:
            self._free_trim = free_trim(cfg.model.vehicle, cfg.model.planing_model)
        u_law[i] = probe_command(self._free_trim[i], monitors[i].angle, cfg.active.release_threshold)
        u = []
        for j in range(2):
            target = saturation(u_law[j], limits.u_max[j])
            move = limits.rate[j] * dt if limits.rate[j] < math.inf else math.inf
            u.append(f.command[j] + max(-move, min(move, target - f.command[j])))
        return sample._replace(u=tuple(u), u_law=tuple(u_law), chi1=(0.0, 0.0), chi2=(0.0, 0.0)), ref, new

    def outputs(self, inputs: tuple, t: float) -> tuple:
        sample, ref, active = self._sample(inputs, t)
        epsilon = adaptive_gain(t, self.config.gains, self.start_time)
        fin, cav = active.monitors
        return (sample.u + self.rho_hat + (epsilon,) + sample.e1 + sample.e2 + ref.x1d + ref.x2d + sample.u_law
                + sample.chi1 + sample.chi2 + (fin.residual, cav.residual, fin.locked, cav.locked))

    def advance(self, inputs: tuple, t: float, h: float) -> None:
        sample, ref, active = self._sample(inputs, t)
        omega = self.config.gains.prefilter_bandwidth
        if omega < math.inf:
            raw, _ = self._reference(inputs, t)
            self.shaping = shaping_advance(self._shaping(inputs, raw), h, omega)
        locked = [i for i, m in enumerate(active.monitors) if m.locked]
        if len(locked) == 1:
            # reconfigured: the adaptation rests, the filter continues from the command issued, sigma (the integral
            # of z - z_d) integrates while the free actuator is within its magnitude limit (no wind-up)
            free = 1 - locked[0]
            sigma = active.sigma
            if abs(sample.u_law[free]) < self.config.limits.u_max[free]:
                sigma += h * (inputs[0] - ref.x1d[0])
            self.active = active._replace(sigma=sigma)
            self.filter = FilterMemory(sample.u, t, (0.0, 0.0), (0.0, 0.0))
        elif locked:
            self.active = active
            self.filter = FilterMemory(sample.u, t, (0.0, 0.0), (0.0, 0.0))
        else:
            self.active = active
            self.rho_hat, self.filter = self.config.advance(self.rho_hat, self.filter, sample, t, h, self.start_time)
        self._last = None

    def state(self) -> dict:
        f, a = self.filter, self.active
        return {"rho_hat": list(self.rho_hat), "filter": {"command": list(f.command), "t_prev": f.t_prev,
                                                          "chi1": list(f.chi1), "chi2": list(f.chi2)},
                "active": {"monitors": [list(m) for m in a.monitors], "sigma": a.sigma, "t_prev": a.t_prev,
                           "wall": a.wall},
                "shaping": None if self.shaping is None else list(self.shaping)}

    def restore(self, state: Mapping[str, Any]) -> None:
        self.rho_hat = tuple(float(v) for v in state["rho_hat"])
        f = state["filter"]

        def pair(key: str) -> tuple[float, float]:
            return float(f[key][0]), float(f[key][1])

        def opt(v):
            return None if v is None else float(v)

        self.filter = FilterMemory(pair("command"), opt(f["t_prev"]), pair("chi1"), pair("chi2"))
        a = state["active"]
        monitors = tuple(Monitor(opt(m[0]), opt(m[1]), bool(m[2]), float(m[3]), float(m[4]), opt(m[5]), float(m[6]),
                                 float(m[7])) for m in a["monitors"])
        if len(monitors) != 2:
            raise ValueError(f"expected 2 actuator monitors, got {len(monitors)}")
        self.active = ActiveMemory(monitors, float(a["sigma"]), opt(a["t_prev"]), int(a["wall"]))
        shaping = state["shaping"]
        self.shaping = None if shaping is None else ShapedReference(*(float(v) for v in shaping))
        self._last = None


# ---------------------------------------------------------------------------------------------
# Actuator block: saturation and faults (18), (41), (42)
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FaultConfig:
    """The actuator block: the faults of the fin and of the cavitator."""

    fin: ActuatorFaults = field(default_factory=ActuatorFaults)
    cavitator: ActuatorFaults = field(default_factory=ActuatorFaults)

    def event_times(self) -> list[float]:
        """Onset and end times of every enabled fault: the master puts a communication point on each."""
        return window_times(w for f in (self.fin, self.cavitator) for w in f.windows())

    def fault_onsets(self, start: float) -> dict[str, float]:
        """``actuator.fault`` -> onset of every fault of either actuator
        (:meth:`~.faults.ActuatorFaults.fault_onsets`)."""
        return {f"{a}.{name}": t for a, f in zip(ACTUATORS, (self.fin, self.cavitator))
                for name, t in f.fault_onsets(start).items()}

    def fault_onset(self, start: float) -> float | None:
        """The earliest onset of a fault (:meth:`fault_onsets`), or None when there is none."""
        return min(self.fault_onsets(start).values(), default=None)

    def output(self, u: tuple, t: float, states: tuple[ActuatorState, ActuatorState]):
        """((fin sample, cavitator sample), new states) for u = (delta_f_cmd, delta_c_cmd) sampled at t."""
        fin, sf = actuator_output(u[0], t, self.fin, states[0])
        cav, sc = actuator_output(u[1], t, self.cavitator, states[1])
        return (fin, cav), (sf, sc)


class FaultBlock(Block):
    """Sampled actuator block: at the start of each step it applies saturation, rate limit, stuck,
    multiplicative and additive faults to the command and holds the result over the step."""

    PARAMETERS = (prefixed("fin", ACTUATOR_SPECS, what="Fin: ")
                  + prefixed("cavitator", ACTUATOR_SPECS, what="Cavitator: "))
    INPUTS = [
        SignalSpec("delta_f_cmd", "Commanded fin deflection", "rad"),
        SignalSpec("delta_c_cmd", "Commanded cavitator deflection", "rad"),
    ]
    OUTPUTS = [
        SignalSpec("delta_f", "Fin deflection tau_1 reaching the vehicle (Eq 18), held over the step", "rad"),
        SignalSpec("delta_c", "Cavitator deflection tau_2 reaching the vehicle (Eq 18), held over the step", "rad"),
        SignalSpec("g_f", "Fin effectiveness Gamma_g,1 at the sample (Eqs 18, 41)", "1", start=1.0),
        SignalSpec("g_c", "Cavitator effectiveness Gamma_g,2 at the sample (Eqs 18, 41)", "1", start=1.0),
        SignalSpec("d_f", "Fin additive fault Gamma_d,1 at the sample (Eqs 18, 42)", "rad"),
        SignalSpec("d_c", "Cavitator additive fault Gamma_d,2 at the sample (Eqs 18, 42)", "rad"),
        SignalSpec("delta_f_pos", "Fin servo position at the sample, as the servo reports it: after saturation, rate "
                   "limit and lock, before Gamma_g and Gamma_d; held over the step", "rad"),
        SignalSpec("delta_c_pos", "Cavitator servo position at the sample, as the servo reports it: after "
                   "saturation, rate limit and lock, before Gamma_g and Gamma_d; held over the step", "rad"),
    ]
    SAMPLED = True

    @classmethod
    def configure(cls, values: Mapping[str, Any]) -> FaultConfig:
        v = checked_values(cls.table(), values)
        return FaultConfig(*(ActuatorFaults.from_values(a, unprefixed(a, v)) for a in ACTUATORS))

    def reset(self) -> None:
        self.memory = (ActuatorState(), ActuatorState())
        self._last: tuple | None = None

    def _compute_sample(self, inputs: tuple, t: float):
        return self.config.output(inputs, t, self.memory)

    def outputs(self, inputs: tuple, t: float) -> tuple:
        (fin, cav), _ = self._sample(inputs, t)
        return (fin.tau, cav.tau, fin.g, cav.g, fin.d, cav.d, fin.position, cav.position)

    def advance(self, inputs: tuple, t: float, h: float) -> None:
        _, self.memory = self._sample(inputs, t)
        self._last = None

    def state(self) -> dict:
        return {"memory": [list(m) for m in self.memory]}

    def restore(self, state: Mapping[str, Any]) -> None:
        self.memory = tuple(ActuatorState(*m) for m in state["memory"])
        self._last = None



# ---------------------------------------------------------------------------------------------
# Sensor block: faults between the vehicle's state and the controller (beyond the paper)
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SensorConfig:
    """The sensor block: the faults of each measured signal, in the order of :data:`~.parameters.SENSOR_SIGNALS`."""

    signals: tuple[SignalFaults, ...] = tuple(SignalFaults() for _ in SENSOR_SIGNALS)

    @property
    def any_enabled(self) -> bool:
        return any(f.any_enabled for f in self.signals)

    def event_times(self) -> list[float]:
        """Onset and end times of every enabled sensor fault: the master puts a communication point on each."""
        return window_times(w for f in self.signals for w in f.windows().values())

    def fault_onsets(self, start: float) -> dict[str, float]:
        """``signal.fault`` -> onset of every enabled sensor fault."""
        return {f"{s}.{name}": w.onset for s, f in zip(SENSOR_SIGNALS, self.signals)
                for name, w in f.windows().items() if w.enabled}


_MEASURED = {"z": "depth z", "theta": "pitch angle theta", "w": "body-z velocity w", "q": "pitch rate q"}


class SensorBlock(Block):
    """Sampled sensor block: at the start of each step it reads the vehicle's true z, theta, w, q, applies each
    signal's faults (scale, bias, drift, noise, freeze) and holds the measured values over the step.  With
    every fault off the measured values are the true ones, exactly."""

    PARAMETERS = [spec for signal, unit in SENSOR_SIGNALS.items()
                  for spec in prefixed(signal, sensor_fault_specs(unit), what=f"{signal} sensor: ")]
    INPUTS = [SignalSpec(s, f"True {_MEASURED[s]} from the vehicle", unit) for s, unit in SENSOR_SIGNALS.items()]
    OUTPUTS = [SignalSpec(f"{s}_meas", f"Measured {_MEASURED[s]}: the true value with the sensor's faults, held over "
                          "the step", unit) for s, unit in SENSOR_SIGNALS.items()]
    PASSTHROUGH = {f"{s}_meas": s for s in SENSOR_SIGNALS}
    SAMPLED = True

    @classmethod
    def configure(cls, values: Mapping[str, Any]) -> SensorConfig:
        v = checked_values(cls.table(), values)
        return SensorConfig(tuple(SignalFaults.from_values(s, unprefixed(s, v)) for s in SENSOR_SIGNALS))

    def reset(self) -> None:
        self.memory = SensorState()
        self._active = self.config.any_enabled
        self._last: tuple | None = None

    def _compute_sample(self, inputs: tuple, t: float):
        if not self._active:  # no fault configured: the true values, and one more sample taken
            return inputs, SensorState(self.memory.samples + 1, self.memory.frozen)
        return sensor_output(inputs, t, self.config.signals, self.memory)

    def outputs(self, inputs: tuple, t: float) -> tuple:
        return tuple(self._sample(inputs, t)[0])

    def advance(self, inputs: tuple, t: float, h: float) -> None:
        _, self.memory = self._sample(inputs, t)
        self._last = None

    def state(self) -> dict:
        return {"samples": self.memory.samples, "frozen": list(self.memory.frozen)}

    def restore(self, state: Mapping[str, Any]) -> None:
        frozen = tuple(None if v is None else float(v) for v in state["frozen"])
        if len(frozen) != len(SENSOR_SIGNALS):
            raise ValueError(f"expected {len(SENSOR_SIGNALS)} frozen values, got {len(frozen)}")
        self.memory = SensorState(int(state["samples"]), frozen)
        self._last = None
