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


class ShapedReference(NamedTuple):
    """The prefilter's state: the shaped depth's offset from the reference, e = z_r - z_d, and its first two
    derivatives."""

    e: float
    e_dot: float
    e_ddot: float


def shaping_start(x: tuple, raw: RefSample, V: float) -> ShapedReference:
    """The prefilter at the first sample: the shaped depth at the measured depth and vertical speed z' = w cos(theta)
    - V sin(theta) (Eq 1) with no acceleration, so that the law starts with no tracking error to correct in one
    stroke."""
    z, theta, w, _ = x
    return ShapedReference(z - raw.x1d[0], w * math.cos(theta) - V * math.sin(theta) - raw.x1d_dot[0],
                           -raw.x1d_ddot[0])


def shaping_jerk(s: ShapedReference, omega: float) -> float:
    """The third derivative of e in the critically damped prefilter (s + omega)^3 e = 0."""
    return -omega ** 3 * s.e - 3.0 * omega ** 2 * s.e_dot - 3.0 * omega * s.e_ddot


def shaped_sample(s: ShapedReference, raw: RefSample, omega: float, V: float) -> RefSample:
    """The reference the law tracks: the depth z_d + e, and the pitch kept consistent with it at the reference's w_d
    (as for the depth profiles above, theta_d = (w_d - z_d')/V, so theta_r = theta_d - e'/V and q_r = q_d - e''/V)."""
    e3 = shaping_jerk(s, omega)
    (zd, thd), (zd1, thd1), (zd2, thd2), (wd, qd), (wd1, qd1) = raw
    return RefSample((zd + s.e, thd - s.e_dot / V), (zd1 + s.e_dot, thd1 - s.e_ddot / V),
                     (zd2 + s.e_ddot, thd2 - e3 / V), (wd, qd - s.e_ddot / V), (wd1, qd1 - e3 / V))


def shaping_advance(s: ShapedReference, h: float, omega: float) -> ShapedReference:
    """The prefilter over [t, t + h]: one classical RK4 step of the linear, unforced (s + omega)^3 e = 0."""
    def f(v):
        return v[1], v[2], shaping_jerk(ShapedReference(*v), omega)

    v = tuple(s)
    k1 = f(v)
    k2 = f(tuple(a + 0.5 * h * b for a, b in zip(v, k1)))
    k3 = f(tuple(a + 0.5 * h * b for a, b in zip(v, k2)))
    k4 = f(tuple(a + h * b for a, b in zip(v, k3)))
    return ShapedReference(*(a + h / 6.0 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(v, k1, k2, k3, k4)))
