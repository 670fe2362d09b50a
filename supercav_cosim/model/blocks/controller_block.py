"""The controller block: the reference (built in or on inputs, through the prefilter) and a control law of
``model/laws/`` (its ``law`` parameter names it), sampled: at the start of each step it reads the measured states,
the reference and the servos' reported positions, computes the command and holds it over the step."""
from __future__ import annotations

import math
from collections import namedtuple
from operator import itemgetter
from typing import Any, Mapping

from ..estimation import (
    EstimatorConfig,
    EstimatorMemory,
    advanced,
    corrected,
    servo_positions,
    steady_state_gains,
)
from ..laws import REGISTRY, law_class
from ..laws.law import ActuatorLimits, ControlGains, ControllerConfig
from ..nominal import NominalModel, with_planing
from ..parameters import (
    ACTUATORS,
    ESTIMATOR_PLANING,
    ESTIMATOR_SPECS,
    GAIN_SPECS,
    LIMIT_SPECS,
    NOMINAL_OPTION_SPECS,
    REFERENCE_SPECS,
    SENSOR_SIGNALS,
    VEHICLE_SPECS,
)
from ..reference import (
    ReferenceConfig,
    RefSample,
    ShapedReference,
    external_sample,
    shaped_sample,
    shaping_advance,
    shaping_start,
)
from ..specs import SignalSpec, checked_values, prefixed, unprefixed
from ..vehicle import VehicleParams
from .block import Block

_EXTERNAL = "(reference.kind = external)"


def _laws_own_parameters() -> list:
    """Every registered law's own parameters, in the registry's order, each once."""
    seen, out = set(), []
    for law in REGISTRY.values():
        for spec in law.PARAMETERS:
            if spec.name not in seen:
                seen.add(spec.name)
                out.append(spec)
    return out


class ControllerBlock(Block):
    """Sampled controller: at the start of each step it reads the states and the reference, computes u and
    holds it over the step (zero-order hold); the law's memory (rho_hat of (32), the filter's) is integrated over
    the step."""

    PARAMETERS = (GAIN_SPECS + _laws_own_parameters()
                  + prefixed("limits", prefixed("fin", LIMIT_SPECS, what="Fin: ")
                             + prefixed("cavitator", LIMIT_SPECS, what="Cavitator: "))
                  + prefixed("nominal", VEHICLE_SPECS + NOMINAL_OPTION_SPECS, what="Nominal model: ")
                  + prefixed("reference", REFERENCE_SPECS, what="Reference: ")
                  + prefixed("estimator", ESTIMATOR_SPECS, what="Estimator: "))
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
        SignalSpec("fin_residual", "ftc_active: |reported fin position - where the servo model has it| at the "
                   "sample (with an ideal servo the previous fin command; 0 for the other laws)", "rad"),
        SignalSpec("cavitator_residual", "ftc_active: |reported cavitator position - where the servo model has it| "
                   "at the sample (with an ideal servo the previous cavitator command; 0 for the other laws)", "rad"),
        SignalSpec("fin_locked", "ftc_active: the fin is isolated as locked and the law reconfigured (false for the "
                   "other laws)", kind=bool, start=False),
        SignalSpec("cavitator_locked", "ftc_active: the cavitator is isolated as locked and the law reconfigured "
                   "(false for the other laws)", kind=bool, start=False),
    ] + [SignalSpec(f"{s}_hat", f"{what} the law flies on at the sample: the state estimator's estimate "
                    "(estimator.enabled) or the measured value", unit)
         for s, what, unit in (("z", "Depth", "m"), ("theta", "Pitch angle", "rad"), ("w", "Body-z velocity", "m/s"),
                               ("q", "Pitch rate", "rad/s"))] + [
        SignalSpec("d_w_hat", "Heave disturbance acceleration d_w the state estimator estimates at the sample (0 when "
                   "it is off)", "m/s2"),
        SignalSpec("d_q_hat", "Pitch disturbance acceleration d_q the state estimator estimates at the sample (0 when "
                   "it is off)", "rad/s2"),
    ] + [SignalSpec(f"{a}_alarm", f"ftc_active: the monitor's test has fired on the {a} (residual above "
                    f"fdi.residual_threshold, or a CUSUM alarm until its isolation ends) or the {a} is locked (false "
                    "for the other laws)", kind=bool, start=False) for a in ACTUATORS] + [
        SignalSpec(f"{a}_slow", f"ftc_active: the {a} is isolated as slow, the law flying on the rate seen (false "
                   "for the other laws)", kind=bool, start=False) for a in ACTUATORS]
    SAMPLED = True
    #: what an output holds when the law gives it no value: its declared start value
    _UNSET = {s.name: s.start for s in OUTPUTS}
    #: the outputs of a dict of them by name, in OUTPUTS order
    _IN_ORDER = itemgetter(*_UNSET)
    #: the inputs the law flies on with the estimator: its states in place of the measured, and its disturbances
    _Flown = namedtuple("Flown", [s.name for s in INPUTS] + ["d_w", "d_q"])

    @classmethod
    def configure(cls, values: Mapping[str, Any]) -> ControllerConfig:
        table = cls.table()
        v = checked_values(table, values)
        nominal = unprefixed("nominal", v)
        planing = table["nominal.planing_model"].choice_name(nominal.pop("planing_model"))
        law = table["law"].choice_name(v["law"])
        return ControllerConfig(law=law, gains=ControlGains.from_values(v),
                                model=NominalModel(VehicleParams.from_values(nominal), planing),
                                reference=ReferenceConfig.from_values(unprefixed("reference", v)),
                                limits=ActuatorLimits.from_values(v), own=law_class(law).own_config(v),
                                estimator=EstimatorConfig.from_values(unprefixed("estimator", v)))

    def reset(self) -> None:
        self.law = law_class(self.config.law)(self.config, self.start_time)
        self._values = dict(self._UNSET)
        self.shaping: ShapedReference | None = None
        self.estimate = EstimatorMemory() if self.config.estimator.enabled else None
        self._estimator_model = with_planing(self.config.model, self.config.estimator.planing_model)
        self._law_models: dict[str, NominalModel] = {}
        self._gains: tuple | None = None   # (h, the estimator's gain table for h)
        self._last: tuple | None = None

    def _shaping(self, measured, raw: RefSample) -> ShapedReference:
        if self.shaping is not None:
            return self.shaping
        return shaping_start((measured.z, measured.theta, measured.w, measured.q), raw, self.config.model.vehicle.V)

    def _reference(self, measured, t: float) -> tuple[RefSample, RefSample]:
        """(the reference as given, the reference the law tracks: the prefilter's when it has one)."""
        cfg = self.config
        if cfg.reference.kind == "external":
            m = measured
            raw = external_sample(m.z_ref, m.theta_ref, m.w_ref, m.q_ref, m.z_ref_dot, m.theta_ref_dot, m.z_ref_ddot,
                                  m.theta_ref_ddot, m.w_ref_dot, m.q_ref_dot)
        else:
            raw = cfg.reference_at(t)
        omega = cfg.gains.prefilter_bandwidth
        if omega == math.inf:
            return raw, raw
        return raw, shaped_sample(self._shaping(measured, raw), raw, omega, cfg.model.vehicle.V)

    def _estimated(self, measured, t: float):
        """(the inputs with the states the law flies on, the estimate and the signals' next sample indices)."""
        mem, cfg = self.estimate, self.config
        table = None
        if mem.h:
            if self._gains is None or self._gains[0] != mem.h:  # one lookup per step size, not per step
                self._gains = (mem.h, steady_state_gains(cfg.estimator, self._estimator_model, mem.h))
            table = self._gains[1]
        x, next_sample = corrected(mem, (measured.z, measured.theta, measured.w, measured.q), t, self.start_time,
                                   cfg.estimator, table)
        disturbance = x[4:] if cfg.estimator.feedforward else (0.0, 0.0)
        flown = self._Flown(*measured._replace(z=x[0], theta=x[1], w=x[2], q=x[3]), *disturbance)
        return flown, (x, next_sample)

    def _compute_sample(self, inputs: tuple, t: float):
        measured = self.Inputs._make(inputs)
        estimate = None
        if self.estimate is not None:
            measured, estimate = self._estimated(measured, t)
        raw, ref = self._reference(measured, t)
        return self.law.sample(measured, ref, t), measured, raw, ref, estimate

    def outputs(self, inputs: tuple, t: float) -> tuple:
        sample, flown, _, ref, estimate = self._sample(inputs, t)
        values = self._values   # the outputs the law does not give hold their start values
        values.update(self.law.outputs(sample, t))
        (values["z_d"], values["theta_d"]), (values["w_d"], values["q_d"]) = ref.x1d, ref.x2d
        values["z_hat"], values["theta_hat"], values["w_hat"], values["q_hat"] = flown.z, flown.theta, flown.w, flown.q
        if estimate is not None:
            values["d_w_hat"], values["d_q_hat"] = estimate[0][4:]
        return self._IN_ORDER(values)

    def advance(self, inputs: tuple, t: float, h: float) -> None:
        sample, measured, raw, ref, estimate = self._sample(inputs, t)
        omega = self.config.gains.prefilter_bandwidth
        if omega < math.inf:
            self.shaping = shaping_advance(self._shaping(measured, raw), h, omega)
        self.law.advance(sample, measured, ref, t, h)
        if estimate is not None:
            cfg = self.config
            issued = self.law.outputs(sample, t)
            positions = self.law.servo_positions(sample) or servo_positions(
                (measured.delta_f_meas, measured.delta_c_meas), (issued["delta_f_cmd"], issued["delta_c_cmd"]),
                cfg.limits, h)
            self.estimate = advanced(self.estimate, *estimate, positions, t, h, cfg.estimator,
                                     self._estimating_model(sample))
        self._last = None

    def _estimating_model(self, sample) -> NominalModel:
        """The estimator's model at this sample: ``estimator.planing_model``'s, or with ``law`` the planing reading
        the law flies on then (ftc_active's reconfigured law's while an actuator is locked)."""
        cfg = self.config
        if cfg.estimator.planing_model != ESTIMATOR_PLANING["law"]:
            return self._estimator_model
        name = self.law.planing_model(sample)
        if name is None:
            return self._estimator_model
        if name not in self._law_models:  # built once: the model's matrices are cached on it
            self._law_models[name] = with_planing(cfg.model, ESTIMATOR_PLANING[name])
        return self._law_models[name]

    def state(self) -> dict:
        e = self.estimate
        estimator = None if e is None else {"x": None if e.x is None else list(e.x),
                                            "next_sample": list(e.next_sample),
                                            "history": [[ti, list(xi)] for ti, xi in e.history], "h": e.h}
        return {**self.law.state(), "shaping": None if self.shaping is None else list(self.shaping),
                "estimator": estimator}

    def restore(self, state: Mapping[str, Any]) -> None:
        self.law.restore(state)
        shaping = state["shaping"]
        self.shaping = None if shaping is None else ShapedReference(*(float(v) for v in state["shaping"]))
        e = state["estimator"]
        if (e is None) != (self.estimate is None):
            raise ValueError("the state's estimator does not match estimator.enabled")
        if e is not None:
            x = None if e["x"] is None else tuple(float(v) for v in e["x"])
            next_sample = tuple(int(v) for v in e["next_sample"])
            history = tuple((float(ti), tuple(float(v) for v in xi)) for ti, xi in e["history"])
            if (x is not None and len(x) != 6) or len(next_sample) != len(SENSOR_SIGNALS) or any(
                    len(xi) != 4 for _, xi in history):
                raise ValueError("the estimator's state has the wrong shape")
            self.estimate = EstimatorMemory(x, next_sample, history, float(e["h"]))
        self._last = None
