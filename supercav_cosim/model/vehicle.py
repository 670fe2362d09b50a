"""Vehicle parameters of Table 1 and the quantities derived from them (Eqs 2, 11, 12).

One frozen dataclass, :class:`VehicleParams`, holds Table 1 plus the water density rho (the paper does
not give it; docs/MODEL.md takes 1000 kg/m^3).  The plant and the controller's nominal model each hold
one instance, so a model mismatch is one edit of one of them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import cached_property
from typing import Any, Mapping

from .parameters import VEHICLE_SPECS, default_field
from .specs import ParameterError, checked_values, spec_table

VEHICLE_TABLE = spec_table(VEHICLE_SPECS)


@dataclass(frozen=True)
class VehicleParams:
    """Table 1 parameters (SI units) with the derived quantities of Eqs (2), (11), (12).

    Construction validates every value and the derived cavity geometry; a non-physical value raises
    :class:`~.specs.ParameterError` naming the parameter.
    """

    g: float = default_field(VEHICLE_SPECS, "g")
    m: float = default_field(VEHICLE_SPECS, "m")
    R_n: float = default_field(VEHICLE_SPECS, "R_n")
    R: float = default_field(VEHICLE_SPECS, "R")
    L: float = default_field(VEHICLE_SPECS, "L")
    C_x0: float = default_field(VEHICLE_SPECS, "C_x0")
    n: float = default_field(VEHICLE_SPECS, "n")
    V: float = default_field(VEHICLE_SPECS, "V")
    sigma: float = default_field(VEHICLE_SPECS, "sigma")
    rho: float = default_field(VEHICLE_SPECS, "rho")

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, VEHICLE_TABLE[f.name].check(getattr(self, f.name)))
        # Eq (11)-(12) need 1.92/sigma - 3 > 0, K1 > 0 (fractional powers) and a positive K2^2.
        if 1.92 / self.sigma - 3.0 <= 0.0:
            raise ParameterError("sigma", self.sigma, "must be < 0.64 so that 1.92/sigma - 3 > 0 in Eq (12)")
        if self.K1 <= 0.0:
            raise ParameterError("L", self.L, "too short for the cavitator: K1 of Eq (12) must be > 0")
        k2_squared = 1.0 - (1.0 - 4.5 * self.sigma / (1.0 + self.sigma)) * self.K1 ** (40.0 / 17.0)
        if k2_squared <= 0.0:
            raise ParameterError("L", self.L, "the cavity of Eq (11) closes before the tail (K2^2 <= 0)")
        if self.R_c <= self.R:
            raise ParameterError("R", self.R, f"must be smaller than the cavity radius R_c = {self.R_c:.6g} m")

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> "VehicleParams":
        """From a ``{name: value}`` dict of Table 1 names; unknown names are an error."""
        return cls(**checked_values(VEHICLE_TABLE, values))

    def values(self) -> dict[str, float]:
        """The Table 1 values as a ``{name: value}`` dict."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    # ---- Eq (2): mass properties ----------------------------------------------------------
    @cached_property
    def M(self) -> float:
        """Mass, M = 7/9 m rho pi R^2 L  (Eq 2)."""
        return 7.0 / 9.0 * self.m * self.rho * math.pi * self.R**2 * self.L

    @cached_property
    def x_cg(self) -> float:
        """Centre of gravity on the body x axis, x_cg = -17/28 L  (Eq 2)."""
        return -17.0 / 28.0 * self.L

    @cached_property
    def I_y(self) -> float:
        """Pitch inertia about the cavitator, cone plus cylinder  (Eq 2)."""
        k = self.m * self.rho * math.pi
        return 11.0 / 60.0 * k * self.R**4 * self.L + 133.0 / 405.0 * k * self.R**2 * self.L**3

    # ---- Eq (11)-(12): cavity ---------------------------------------------------------------
    @cached_property
    def K1(self) -> float:
        """K1 = L/R_n (1.92/sigma - 3)^-1 - 1  (Eq 12)."""
        return self.L / self.R_n / (1.92 / self.sigma - 3.0) - 1.0

    @cached_property
    def K2(self) -> float:
        """K2 = [1 - (1 - 4.5 sigma/(1+sigma)) K1^(40/17)]^0.5  (Eq 12)."""
        return math.sqrt(1.0 - (1.0 - 4.5 * self.sigma / (1.0 + self.sigma)) * self.K1 ** (40.0 / 17.0))

    @cached_property
    def R_c(self) -> float:
        """Cavity radius at the planing location, R_c = R_n (0.82 (1+sigma)/sigma)^0.5 K2  (Eq 11)."""
        return self.R_n * math.sqrt(0.82 * (1.0 + self.sigma) / self.sigma) * self.K2

    @cached_property
    def R_c_dot(self) -> float:
        """Cavity contraction rate (Eq 11), m/s (negative: the cavity closes towards the tail)."""
        s = self.sigma
        return (-20.0 / 17.0 * math.sqrt(0.82 * (1.0 + s) / s) * self.V * (1.0 - 4.5 * s / (1.0 + s))
                * self.K1 ** (23.0 / 17.0)) / (self.K2 * (1.92 / s - 3.0))

    # ---- force scales used by Eqs (6), (8), (9), (14) and (16) ------------------------------
    @cached_property
    def cavitator_force_scale(self) -> float:
        """1/2 rho V^2 pi R_n^2 C_x0 (1 + sigma), the common factor of Eqs (6), (8), (14) and C of (16), N."""
        return 0.5 * self.rho * self.V**2 * math.pi * self.R_n**2 * self.C_x0 * (1.0 + self.sigma)

    @cached_property
    def planing_force_scale(self) -> float:
        """1/2 pi rho R^2 V^2, the common factor of Eq (9), N."""
        return 0.5 * math.pi * self.rho * self.R**2 * self.V**2

    @cached_property
    def planing_threshold(self) -> float:
        """(R_c - R)/L: |theta| beyond which the tail touches the cavity wall (Eqs 10, 13), rad."""
        return (self.R_c - self.R) / self.L

    @cached_property
    def inertia_matrix(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """J = [[M, -M x_cg], [-M x_cg, I_y]]  (Eqs 2, 16)."""
        return ((self.M, -self.M * self.x_cg), (-self.M * self.x_cg, self.I_y))

    @cached_property
    def inverse_inertia_matrix(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """J^-1, used by the plant (Eq 2) and the barred matrices of Eq (17)."""
        return inverse2(self.inertia_matrix)


Mat2 = tuple[tuple[float, float], tuple[float, float]]


def inverse2(a: Mat2) -> Mat2:
    """Inverse of a 2x2 matrix given as nested tuples."""
    (p, q), (r, s) = a
    det = p * s - q * r
    if det == 0.0:
        raise ZeroDivisionError("singular 2x2 matrix")
    return ((s / det, -q / det), (-r / det, p / det))


def matmul2(a: Mat2, b: Mat2) -> Mat2:
    """Product of two 2x2 matrices."""
    return ((a[0][0] * b[0][0] + a[0][1] * b[1][0], a[0][0] * b[0][1] + a[0][1] * b[1][1]),
            (a[1][0] * b[0][0] + a[1][1] * b[1][0], a[1][0] * b[0][1] + a[1][1] * b[1][1]))


def matvec2(a: Mat2, x0: float, x1: float) -> tuple[float, float]:
    """a @ [x0, x1]."""
    return (a[0][0] * x0 + a[0][1] * x1, a[1][0] * x0 + a[1][1] * x1)
