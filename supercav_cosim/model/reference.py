"""Reference trajectories x1d = (z_d, theta_d), x2d = (w_d, q_d) and the derivatives the laws need.

The laws (23), (25), (31) use x1d, its first and second derivatives, x2d and its first derivative.
Kinds:

* ``setpoint``: constant (z, theta, w, q); the paper's step experiment (z_d = -1 m, rest 0).
* ``step``: depth z until ``time``, then ``z_final``; theta, w, q constant (derivatives taken as 0).
* ``ramp``: depth z + rate (t - time) after ``time``.
* ``sine``: depth z + amplitude cos(omega t + phase).  With z = -1, amplitude = 1, omega = 1 this is the
  project's reading of the continuous tracking (43) (docs/MODEL.md, "References"): z_d = cos t - 1, z_d' = -sin t.
* ``external`` (FMU only): the reference arrives on the controller's inputs.

For ``ramp`` and ``sine`` the pitch reference is chosen consistent with the kinematics at constant w_d,
x1d' = A x1d + x2d (Section 3.2): theta_d = (w_d - z_d')/V and q_d = theta_d' = -z_d''/V.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, NamedTuple

from .parameters import REFERENCE_SPECS, default_field
from .specs import checked_values, spec_table

REFERENCE_TABLE = spec_table(REFERENCE_SPECS)


class RefSample(NamedTuple):
    """The reference at one instant: x1d, x1d', x1d'', x2d, x2d' (each a (first, second) pair)."""

    x1d: tuple[float, float]
    x1d_dot: tuple[float, float]
    x1d_ddot: tuple[float, float]
    x2d: tuple[float, float]
    x2d_dot: tuple[float, float]


@dataclass(frozen=True)
class ReferenceConfig:
    """Parameters of the built-in reference generator (see the module docstring)."""

    kind: str = default_field(REFERENCE_SPECS, "kind")
    z: float = default_field(REFERENCE_SPECS, "z")
    theta: float = default_field(REFERENCE_SPECS, "theta")
    w: float = default_field(REFERENCE_SPECS, "w")
    q: float = default_field(REFERENCE_SPECS, "q")
    time: float = default_field(REFERENCE_SPECS, "time")
    z_final: float = default_field(REFERENCE_SPECS, "z_final")
    rate: float = default_field(REFERENCE_SPECS, "rate")
    amplitude: float = default_field(REFERENCE_SPECS, "amplitude")
    omega: float = default_field(REFERENCE_SPECS, "omega")
    phase: float = default_field(REFERENCE_SPECS, "phase")

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> "ReferenceConfig":
        v = checked_values(REFERENCE_TABLE, values)
        v["kind"] = REFERENCE_TABLE["kind"].choice_name(v["kind"])
        return cls(**v)


def _depth_profile(z: float, z_dot: float, z_ddot: float, z_dddot: float, w: float, V: float) -> RefSample:
    # Kinematically consistent pitch at constant w_d: theta_d = (w_d - z_d')/V, q_d = -z_d''/V.
    theta_d = (w - z_dot) / V
    q_d = -z_ddot / V
    q_d_dot = -z_dddot / V
    return RefSample((z, theta_d), (z_dot, q_d), (z_ddot, q_d_dot), (w, q_d), (0.0, q_d_dot))


def reference_sample(ref: ReferenceConfig, t: float, V: float) -> RefSample:
    """The built-in reference at time t; V is the (nominal) forward speed used for the pitch reference."""
    kind = ref.kind
    if kind == "setpoint":
        return RefSample((ref.z, ref.theta), (0.0, 0.0), (0.0, 0.0), (ref.w, ref.q), (0.0, 0.0))
    if kind == "step":
        z = ref.z if t < ref.time else ref.z_final
        return RefSample((z, ref.theta), (0.0, 0.0), (0.0, 0.0), (ref.w, ref.q), (0.0, 0.0))
    if kind == "ramp":
        if t < ref.time:
            return _depth_profile(ref.z, 0.0, 0.0, 0.0, ref.w, V)
        return _depth_profile(ref.z + ref.rate * (t - ref.time), ref.rate, 0.0, 0.0, ref.w, V)
    if kind == "sine":
        a, om = ref.amplitude, ref.omega
        c = math.cos(om * t + ref.phase)
        s = math.sin(om * t + ref.phase)
        return _depth_profile(ref.z + a * c, -a * om * s, -a * om * om * c, a * om ** 3 * s, ref.w, V)
    raise ValueError(f"reference kind {kind!r} has no built-in generator")


def external_sample(z: float, theta: float, w: float, q: float, z_dot: float, theta_dot: float,
                    z_ddot: float, theta_ddot: float, w_dot: float, q_dot: float) -> RefSample:
    """A reference given on inputs (the controller FMU's ``reference.kind = external``)."""
    return RefSample((z, theta), (z_dot, theta_dot), (z_ddot, theta_ddot), (w, q), (w_dot, q_dot))
