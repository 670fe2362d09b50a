"""Small dense linear algebra on lists of floats, for the one-off designs of the controller (model/ runs on the
standard library alone, inside the FMUs): products, Gauss-Jordan inversion, and the continuous-time algebraic
Riccati equation by the matrix sign function.

The Riccati solver follows R. Byers, "Solving the algebraic Riccati equation with the matrix sign function",
Linear Algebra Appl. 85 (1987) 267-279: sign(H) of the Hamiltonian H = [[A, -G], [-Q, -A']] (G = B R^-1 B')
by the scaled Newton iteration Z <- (c Z + (c Z)^-1) / 2, c = |det Z|^(-1/2n); then P solves
[W12; W22 + I] P = -[W11 + I; W21] (least squares), W = sign(H).  It needs no eigenvalues, and H has none on
the imaginary axis when (A, B) is stabilizable and (A, Q) detectable.
"""
from __future__ import annotations

Matrix = list[list[float]]


def identity(n: int) -> Matrix:
    return [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]


def transpose(a: Matrix) -> Matrix:
    return [list(r) for r in zip(*a)]


def matmul(a: Matrix, b: Matrix) -> Matrix:
    bt = transpose(b)
    return [[sum(x * y for x, y in zip(row, col)) for col in bt] for row in a]


def add(a: Matrix, b: Matrix, scale: float = 1.0) -> Matrix:
    """a + scale b."""
    return [[x + scale * y for x, y in zip(ra, rb)] for ra, rb in zip(a, b)]


def inverse_and_det(a: Matrix) -> tuple[Matrix, float]:
    """a^-1 and det(a) by Gauss-Jordan elimination with partial pivoting; ValueError when a is singular."""
    n = len(a)
    m = [list(r) + [1.0 if i == j else 0.0 for j in range(n)] for i, r in enumerate(a)]
    det = 1.0
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(m[r][c]))
        if m[p][c] == 0.0:
            raise ValueError("singular matrix")
        if p != c:
            m[c], m[p] = m[p], m[c]
            det = -det
        pivot = m[c][c]
        det *= pivot
        row = [x / pivot for x in m[c]]
        m[c] = row
        for r in range(n):
            if r != c and m[r][c] != 0.0:
                f = m[r][c]
                m[r] = [x - f * y for x, y in zip(m[r], row)]
    return [r[n:] for r in m], det


def inverse(a: Matrix) -> Matrix:
    return inverse_and_det(a)[0]


def least_squares(a: Matrix, b: Matrix) -> Matrix:
    """x minimising |a x - b| for a of full column rank (normal equations)."""
    at = transpose(a)
    return matmul(inverse(matmul(at, a)), matmul(at, b))


def care(a: Matrix, b: Matrix, q: Matrix, r: Matrix, tol: float = 1e-12, max_iter: int = 100) -> Matrix:
    """The stabilizing solution P of A'P + PA - P B R^-1 B' P + Q = 0 (see the module docstring).

    Raises ValueError when the sign iteration does not converge (an eigenvalue of H on or near the imaginary
    axis: (A, B) not stabilizable, or (A, Q) not detectable)."""
    n = len(a)
    g = matmul(matmul(b, inverse(r)), transpose(b))
    at = transpose(a)
    z = [a[i] + [-x for x in g[i]] for i in range(n)] + [[-x for x in q[i]] + [-x for x in at[i]] for i in range(n)]
    for _ in range(max_iter):
        z_inv, det = inverse_and_det(z)
        c = abs(det) ** (-1.0 / (2 * n)) if det != 0.0 else 1.0
        z_next = [[0.5 * (c * x + y / c) for x, y in zip(rz, ri)] for rz, ri in zip(z, z_inv)]
        change = max(abs(x - y) for rn, rz in zip(z_next, z) for x, y in zip(rn, rz))
        size = max(abs(x) for rn in z_next for x in rn)
        z = z_next
        if change <= tol * size:
            break
    else:
        raise ValueError("the matrix sign iteration of the Riccati equation did not converge")
    w11 = [row[:n] for row in z[:n]]
    w12 = [row[n:] for row in z[:n]]
    w21 = [row[:n] for row in z[n:]]
    w22 = [row[n:] for row in z[n:]]
    eye = identity(n)
    lhs = w12 + add(w22, eye)
    rhs = [[-x for x in row] for row in add(w11, eye) + w21]
    p = least_squares(lhs, rhs)
    return [[0.5 * (p[i][j] + p[j][i]) for j in range(n)] for i in range(n)]


def lqr_gain(a: Matrix, b: Matrix, q: Matrix, r: Matrix) -> Matrix:
    """K = R^-1 B' P of the state feedback u = -K x minimising the integral of x'Qx + u'Ru."""
    p = care(a, b, q, r)
    return matmul(matmul(inverse(r), transpose(b)), p)
