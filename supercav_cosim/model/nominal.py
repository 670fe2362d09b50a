"""The controller's nominal model: the small-angle model (16) and its barred form (17).

x1 = (z, theta), x2 = (w, q), u = (delta_f, delta_c):
    x1' = A x1 + x2,    J x2' = B x2 + C u + F_g + F_plane          (16)
    x2' = B_bar x2 + C_bar u + F_g_bar + F_p_bar                      (17, no uncertainty)
with B_bar = J^-1 B, C_bar = J^-1 C, F_g_bar = J^-1 F_g, F_p_bar = J^-1 F_plane.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

from .parameters import ESTIMATOR_PLANING
from .plant import planing_force
from .specs import ParameterError
from .vehicle import Mat2, VehicleParams, inverse2, matmul2, matvec2


@dataclass(frozen=True)
class NominalModel:
    """Matrices of Eqs (16)-(17) for one set of (nominal) vehicle parameters."""

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    planing_model: str = "paper"

    def __post_init__(self) -> None:
        # the laws (25), (31) invert C_bar = J^-1 C, and det C = k^2 n L: no fins, no control law
        if self.vehicle.n <= 0.0:
            raise ParameterError("n", self.vehicle.n, "must be > 0 in the nominal model: the laws (25), (31) invert "
                                                      "C_bar, which is singular without fins")

    @cached_property
    def J(self) -> Mat2:
        """J = [[M, -M x_cg], [-M x_cg, I_y]]  (Eq 16)."""
        return self.vehicle.inertia_matrix

    @cached_property
    def A(self) -> Mat2:
        """A = [[0, -V], [0, 0]]  (Eq 16)."""
        return ((0.0, -self.vehicle.V), (0.0, 0.0))

    @cached_property
    def B(self) -> Mat2:
        """B = 1/2 rho V pi R_n^2 C_x0 (1+sigma) [[-n, -nL], [-nL, -nL^2]] + V [[0, M], [0, -M x_cg]]  (Eq 16)."""
        p = self.vehicle
        k = p.cavitator_force_scale / p.V  # = 1/2 rho V pi R_n^2 C_x0 (1 + sigma)
        n, L = p.n, p.L
        return ((-k * n, -k * n * L + p.V * p.M), (-k * n * L, -k * n * L * L - p.V * p.M * p.x_cg))

    @cached_property
    def C(self) -> Mat2:
        """C = 1/2 rho V^2 pi R_n^2 C_x0 (1+sigma) [[-n, 1], [-nL, 0]]  (Eq 16)."""
        p = self.vehicle
        k = p.cavitator_force_scale
        return ((-k * p.n, k), (-k * p.n * p.L, 0.0))

    @cached_property
    def F_g(self) -> tuple[float, float]:
        """F_g = [M g, -x_cg M g] with cos(theta) ~ 1  (Eqs 5, 16)."""
        p = self.vehicle
        return (p.M * p.g, -p.x_cg * p.M * p.g)

    @cached_property
    def J_inv(self) -> Mat2:
        return self.vehicle.inverse_inertia_matrix

    @cached_property
    def B_bar(self) -> Mat2:
        """B_bar = J^-1 B  (Eq 17)."""
        return matmul2(self.J_inv, self.B)

    @cached_property
    def C_bar(self) -> Mat2:
        """C_bar = J^-1 C  (Eq 17)."""
        return matmul2(self.J_inv, self.C)

    @cached_property
    def C_bar_inv(self) -> Mat2:
        """C_bar^-1 = C^-1 J, used by the control laws (25) and (31)."""
        return inverse2(self.C_bar)

    @cached_property
    def F_g_bar(self) -> tuple[float, float]:
        """F_g_bar = J^-1 F_g  (Eq 17)."""
        return matvec2(self.J_inv, *self.F_g)

    def F_p_bar(self, theta: float, w: float) -> tuple[float, float]:
        """F_p_bar = J^-1 F_plane(theta, w), the nominal planing feed-forward of (17)."""
        return matvec2(self.J_inv, *planing_force(theta, w, self.vehicle, self.planing_model))

    def x2_dot(self, w: float, q: float, theta: float, u: tuple[float, float]) -> tuple[float, float]:
        """x2' = B_bar x2 + C_bar u + F_g_bar + F_p_bar  (Eq 17 without uncertainty)."""
        bx = matvec2(self.B_bar, w, q)
        cu = matvec2(self.C_bar, u[0], u[1])
        fg = self.F_g_bar
        fp = self.F_p_bar(theta, w)
        return (bx[0] + cu[0] + fg[0] + fp[0], bx[1] + cu[1] + fg[1] + fp[1])

    def derivatives(self, x: tuple, u: tuple[float, float]) -> tuple[float, float, float, float]:
        """(z', theta', w', q') of the nominal model (16) at x = (z, theta, w, q)."""
        z, theta, w, q = x
        a = self.A
        x1d = (a[0][0] * z + a[0][1] * theta + w, a[1][0] * z + a[1][1] * theta + q)
        x2d = self.x2_dot(w, q, theta, u)
        return (x1d[0], x1d[1], x2d[0], x2d[1])


def with_planing(model: NominalModel, code: int) -> NominalModel:
    """``model`` with the planing reading ``code`` of :data:`~.parameters.ESTIMATOR_PLANING` (``nominal``, and
    ``law`` to begin with: as it is), for a part of the controller that models planing otherwise than its law
    (ftc_active's reconfigured law, the state estimator)."""
    name = next(n for n, c in ESTIMATOR_PLANING.items() if c == code)
    return model if name in ("nominal", "law", model.planing_model) else replace(model, planing_model=name)
