"""The interface of a control law: what the controller block (``model/blocks/controller_block.py``) holds and
calls, and the configuration every law shares.

A law is a class (:class:`ControlLaw`) registered by its name (``model/laws/__init__.py``).  The block builds
one from its configuration (:class:`ControllerConfig`: the shared gains, the nominal model, the actuator limits
the laws believe in, and the law's own configuration), and at each sample t

* ``sample(measured, ref, t)``: what the law computes at t from the measured inputs (by name:
  ``measured.z``, ``measured.delta_f_meas``) and the reference it tracks, without changing its memory;
* ``outputs(sample, t)``: the controller's outputs it gives, by name, the same names at every sample (those
  it does not give keep their declared start values);
* ``advance(sample, measured, ref, t, h)``: its memory from t to t + h;
* ``state()`` / ``restore(state)``: its memory as JSON-able data and back (the FMU state).

Channel 1 is the force channel (z, w), channel 2 the moment channel (theta, q); kappa1 and kappa2 are per
channel.  The equations are pure functions in the laws' files, each citing its equation.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Mapping, NamedTuple

from ..actuators import Servo, saturation
from ..estimation import EstimatorConfig
from ..nominal import NominalModel
from ..parameters import GAIN_SPECS, LAWS, LIMIT_SPECS, default, default_field
from ..reference import ReferenceConfig, RefSample, reference_sample
from ..specs import ParameterSpec


def _pair(name: str) -> Any:
    return field(default=(default(GAIN_SPECS, f"{name}_1"), default(GAIN_SPECS, f"{name}_2")))


def _gain(name: str) -> Any:
    return default_field(GAIN_SPECS, name)


@dataclass(frozen=True)
class ControlGains:
    """Gains and initial adaptive values, per channel where the paper prints 2-vectors; the defaults are those
    of Section 4, declared in :data:`~..parameters.GAIN_SPECS`."""

    kappa1: tuple[float, float] = _pair("kappa1")
    kappa2: tuple[float, float] = _pair("kappa2")
    lam: float = _gain("lambda")
    gamma: float = _gain("gamma")
    epsilon0: float = _gain("epsilon0")
    rho_hat0: tuple[float, float] = _pair("rho_hat0")
    boundary_layer: float = _gain("boundary_layer")
    filter_bandwidth: float = _gain("filter_bandwidth")
    prefilter_bandwidth: float = _gain("prefilter_bandwidth")

    @classmethod
    def from_values(cls, v: Mapping[str, Any]) -> "ControlGains":
        """From checked flat values named as in :data:`~..parameters.GAIN_SPECS`."""
        return cls(kappa1=(v["kappa1_1"], v["kappa1_2"]), kappa2=(v["kappa2_1"], v["kappa2_2"]), lam=v["lambda"],
                   gamma=v["gamma"], epsilon0=v["epsilon0"], rho_hat0=(v["rho_hat0_1"], v["rho_hat0_2"]),
                   boundary_layer=v["boundary_layer"], filter_bandwidth=v["filter_bandwidth"],
                   prefilter_bandwidth=v["prefilter_bandwidth"])


@dataclass(frozen=True)
class ActuatorLimits:
    """The actuator limits a law keeps its command within: per actuator (fin, cavitator) the magnitude
    |u| <= u_max (rad) and the rate |u'| <= rate (rad/s); inf = none."""

    u_max: tuple[float, float] = field(default=(default(LIMIT_SPECS, "u_max"),) * 2)
    rate: tuple[float, float] = field(default=(default(LIMIT_SPECS, "rate"),) * 2)
    #: the servos the laws believe in (model/actuators.py, :func:`~..actuators.servo_step`); inf = ideal
    natural_frequency: tuple[float, float] = field(default=(default(LIMIT_SPECS, "natural_frequency"),) * 2)
    damping: tuple[float, float] = field(default=(default(LIMIT_SPECS, "damping"),) * 2)

    @property
    def ideal_servos(self) -> bool:
        """Both servos believed ideal: each reaches the command at the sample."""
        return self.natural_frequency[0] == math.inf and self.natural_frequency[1] == math.inf

    def servo(self, i: int) -> Servo:
        """The servo of actuator i (0 fin, 1 cavitator) as the laws believe it."""
        return Servo(self.natural_frequency[i], self.damping[i])

    def clip(self, u: tuple[float, float]) -> tuple[float, float]:
        """u clipped to the magnitude limits (the saturation of Eq 18, per actuator)."""
        return saturation(u[0], self.u_max[0]), saturation(u[1], self.u_max[1])

    @classmethod
    def from_values(cls, v: Mapping[str, Any]) -> "ActuatorLimits":
        """From checked flat values ``limits.<actuator>.u_max`` / ``limits.<actuator>.rate``."""
        return cls(u_max=(v["limits.fin.u_max"], v["limits.cavitator.u_max"]),
                   rate=(v["limits.fin.rate"], v["limits.cavitator.rate"]),
                   natural_frequency=(v["limits.fin.natural_frequency"], v["limits.cavitator.natural_frequency"]),
                   damping=(v["limits.fin.damping"], v["limits.cavitator.damping"]))


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the controller block is parameterised by: the law's name, the shared gains, the nominal model
    (16)-(17), the reference, the actuator limits the laws believe in, the law's own configuration
    (``own``: built by the law from its own parameters, ``ControlLaw.PARAMETERS``; None for a law without), and the
    state estimator the laws fly on when it is enabled (model/estimation.py)."""

    law: str = "ftc"
    gains: ControlGains = field(default_factory=ControlGains)
    model: NominalModel = field(default_factory=NominalModel)
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    limits: ActuatorLimits = field(default_factory=ActuatorLimits)
    own: Any = None
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)

    def reference_at(self, t: float) -> RefSample:
        """The built-in reference at t (the nominal V sets the pitch reference of depth profiles)."""
        return reference_sample(self.reference, t, self.model.vehicle.V)


class ControlSample(NamedTuple):
    """What the backstepping laws compute at one sampling instant."""

    u: tuple[float, float]      # (delta_f_cmd, delta_c_cmd), rad
    e1: tuple[float, float]     # virtual tracking error e1 = x1 - x1d  (21)
    e2: tuple[float, float]     # virtual tracking error e2 = x2 - x2d - xi  (21)
    xi: tuple[float, float]     # virtual control (23)
    # the constrained law's command before its filter, and its compensation states; for the paper's laws
    # u_law = u and chi = 0
    u_law: tuple[float, float] = (0.0, 0.0)
    chi1: tuple[float, float] = (0.0, 0.0)
    chi2: tuple[float, float] = (0.0, 0.0)
    # the constrained laws' servo model at the sample, ((position, speed) of the fin, of the cavitator): where the
    # servos believed in are now; None with ideal servos (they are at the command issued before)
    servo: tuple | None = None

    @property
    def v2(self) -> tuple[float, float]:
        """The compensated error v2 = e2 - chi2 (e2 for the paper's laws), which drives Xi and (32)."""
        return (self.e2[0] - self.chi2[0], self.e2[1] - self.chi2[1])


def sample_outputs(s: ControlSample, rho_hat: tuple[float, float], epsilon: float) -> dict[str, float]:
    """The controller's outputs of a :class:`ControlSample`, by name: the command, the errors (21), the command
    before the filter and the compensation states; and the adaptation's rho_hat and epsilon (32)."""
    return {"delta_f_cmd": s.u[0], "delta_c_cmd": s.u[1], "rho_hat_1": rho_hat[0], "rho_hat_2": rho_hat[1],
            "epsilon": epsilon, "e1_1": s.e1[0], "e1_2": s.e1[1], "e2_1": s.e2[0], "e2_2": s.e2[1],
            "delta_f_law": s.u_law[0], "delta_c_law": s.u_law[1], "chi1_1": s.chi1[0], "chi1_2": s.chi1[1],
            "chi2_1": s.chi2[0], "chi2_2": s.chi2[1]}


def measured_state(measured) -> tuple[float, float, float, float]:
    """(z, theta, w, q) of the controller's named inputs."""
    return measured.z, measured.theta, measured.w, measured.q


def disturbance_estimate(measured) -> tuple[float, float]:
    """(d_w, d_q) the state estimator gives with the inputs it replaced (model/estimation.py), (0, 0) without one."""
    return getattr(measured, "d_w", 0.0), getattr(measured, "d_q", 0.0)


class ControlLaw:
    """Base of the control laws (the module docstring says what the controller block calls)."""

    #: the law's name: in a scenario's ``laws``, the controller's ``law`` parameter by name (parameters.LAWS)
    name: ClassVar[str]
    #: the law's own parameters, beyond the controller's shared ones (declared in parameters.py)
    PARAMETERS: ClassVar[list[ParameterSpec]] = []
    #: the scenario's ``[controller.<law>]`` tables this law takes, in order (a later one wins)
    SCENARIO_TABLES: ClassVar[tuple[str, ...]] = ()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "name" in cls.__dict__ and cls.name not in LAWS:
            raise ValueError(f"law {cls.name!r} is not declared in parameters.LAWS")
        if "SCENARIO_TABLES" not in cls.__dict__ and "name" in cls.__dict__:
            cls.SCENARIO_TABLES = (cls.name,)

    def __init__(self, config: ControllerConfig, start_time: float = 0.0):
        self.config = config
        self.start_time = start_time
        self.reset()

    @classmethod
    def own_config(cls, values: Mapping[str, Any]) -> Any:
        """The law's own configuration from the controller's checked flat values (None: it has none)."""
        return None

    def reset(self) -> None:
        """Back to the law's initial memory."""

    def sample(self, measured, ref: RefSample, t: float) -> Any:
        raise NotImplementedError

    def outputs(self, sample: Any, t: float) -> dict[str, Any]:
        raise NotImplementedError

    def advance(self, sample: Any, measured, ref: RefSample, t: float, h: float) -> None:
        """The law's memory from t to t + h (none by default)."""

    def planing_model(self, sample: Any) -> str | None:
        """The planing reading the law flies on at the sample when it is not the nominal model's (None)."""
        return None

    def servo_positions(self, sample: Any) -> tuple[float, float] | None:
        """Where the law's servo model has the servos at the sample (None: the law has no servo model; the
        estimator then takes the reported positions moved towards the command)."""
        return None

    def state(self) -> dict:
        return {}

    def restore(self, state: Mapping[str, Any]) -> None:
        """Take back :meth:`state` (nothing by default)."""
