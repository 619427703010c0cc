"""Rotating-shaft beam elements and rigid disks, 4 DOF per node.

Node DOF order is ``(x, y, theta_x, theta_y)`` with right-handed rotations about the
fixed axes, so for small angles ``theta_y = dx/dz`` and ``theta_x = -dy/dz``. Each
element owns its consistent mass (translation + rotary inertia), its Timoshenko
stiffness (shear correction as in Przemieniecki) and its gyroscopic matrix; the
assembly only maps element DOFs to global indices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..limits import check_ranges, within

# 4-point Gauss-Legendre rule on [0, 1]: exact for the degree-6 products of Hermite
# cubics that appear in the consistent matrices.
_GX, _GW = np.polynomial.legendre.leggauss(4)
_GX = 0.5 * (_GX + 1.0)
_GW = 0.5 * _GW


@dataclass(frozen=True)
class Material:
    """Isotropic shaft material (SI)."""

    youngs_modulus: float = field(default=208e9, metadata=within(0.0, None, lo_open=True, unit="Pa"))
    poisson_ratio: float = field(default=0.3, metadata=within(0.0, 0.5, hi_open=True))
    density: float = field(default=7850.0, metadata=within(0.0, None, lo_open=True, unit="kg/m^3"))

    def __post_init__(self) -> None:
        check_ranges(self, "shaft")

    @property
    def shear_modulus(self) -> float:
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))


@dataclass(frozen=True)
class ShaftElement:
    """Uniform (hollow) circular beam segment between two nodes (m)."""

    length: float
    outer_diameter: float
    material: Material
    inner_diameter: float = 0.0
    shear: bool = True  # Timoshenko shear flexibility; False gives Euler-Bernoulli

    def __post_init__(self) -> None:
        if self.length <= 0 or self.outer_diameter <= 0:
            raise ValueError(f"shaft element needs positive length and diameter, got {self}")
        if not 0 <= self.inner_diameter < self.outer_diameter:
            raise ValueError("shaft inner diameter must be in [0, outer diameter)")

    @property
    def area(self) -> float:
        return math.pi / 4 * (self.outer_diameter**2 - self.inner_diameter**2)

    @property
    def area_moment(self) -> float:
        """Second moment of area I (m^4); the polar moment is 2 I."""
        return math.pi / 64 * (self.outer_diameter**4 - self.inner_diameter**4)

    def mass_matrix(self) -> np.ndarray:
        """Consistent 8x8 mass: translational plus rotary inertia (kg, kg m^2)."""
        rho, a, i, L = self.material.density, self.area, self.area_moment, self.length
        # int N^T N dz = L S N1 S and int Theta^T Theta dz = S T1 S / L, S = diag(_LENGTH_DOFS(L))
        return (rho * a * L * _N1 + rho * i / L * _T1) * _scale(L)

    def gyroscopic_matrix(self) -> np.ndarray:
        """Skew 8x8 G such that the gyroscopic force is Omega G qdot (kg m^2).

        From the Lagrangian term Omega rho J int(theta_x' theta_y) dz with J = 2 I:
        G = R - R^T, R = rho J int(Theta_x^T Theta_y) dz.
        """
        rho_j = self.material.density * 2.0 * self.area_moment
        r = rho_j / self.length * _R1 * _scale(self.length)
        return r - r.T

    def stiffness_matrix(self) -> np.ndarray:
        """8x8 bending stiffness, both planes (N/m, N, N m)."""
        mat, L = self.material, self.length
        ei = mat.youngs_modulus * self.area_moment
        phi = 0.0
        if self.shear:
            nu = mat.poisson_ratio
            kappa = 6 * (1 + nu) / (7 + 6 * nu)  # solid circular section (Cowper)
            phi = 12 * ei / (kappa * mat.shear_modulus * self.area * L**2)
        kp = ei / ((1 + phi) * L**3) * np.array([
            [12, 6 * L, -12, 6 * L],
            [6 * L, (4 + phi) * L**2, -6 * L, (2 - phi) * L**2],
            [-12, -6 * L, 12, -6 * L],
            [6 * L, (2 - phi) * L**2, -6 * L, (4 + phi) * L**2],
        ])
        k = np.zeros((8, 8))
        for idx, sign in _PLANES:
            k[np.ix_(idx, idx)] += kp * np.outer(sign, sign)
        return k


@dataclass(frozen=True)
class Disk:
    """Rigid disk at a shaft node (kg, kg m^2)."""

    node: int
    mass: float
    polar_inertia: float
    diametral_inertia: float

    def __post_init__(self) -> None:
        if self.mass < 0 or self.polar_inertia < 0 or self.diametral_inertia < 0:
            raise ValueError(f"disk at node {self.node} needs non-negative mass and inertias")

    @classmethod
    def solid(cls, node: int, mass: float, diameter: float, thickness: float) -> Disk:
        r = 0.5 * diameter
        return cls(node, mass, 0.5 * mass * r**2, mass * (3 * r**2 + thickness**2) / 12.0)

    def mass_matrix(self) -> np.ndarray:
        return np.diag([self.mass, self.mass, self.diametral_inertia, self.diametral_inertia])

    def gyroscopic_matrix(self) -> np.ndarray:
        g = np.zeros((4, 4))
        g[2, 3], g[3, 2] = self.polar_inertia, -self.polar_inertia
        return g


# (element DOF indices, sign) of the planar beam (w1, w1', w2, w2') in each plane:
# x-plane: w = x, w' = theta_y; y-plane: w = y, w' = -theta_x.
_PLANES = (
    (np.array([0, 3, 4, 7]), np.array([1.0, 1.0, 1.0, 1.0])),
    (np.array([1, 2, 5, 6]), np.array([1.0, -1.0, 1.0, -1.0])),
)


def _shape_rows(xi: float, L: float):
    """Rows mapping the 8 element DOFs to x, y, theta_x, theta_y at xi = z/L."""
    h = np.array([1 - 3 * xi**2 + 2 * xi**3, L * (xi - 2 * xi**2 + xi**3),
                  3 * xi**2 - 2 * xi**3, L * (-(xi**2) + xi**3)])
    dh = np.array([-6 * xi + 6 * xi**2, L * (1 - 4 * xi + 3 * xi**2),
                   6 * xi - 6 * xi**2, L * (-2 * xi + 3 * xi**2)]) / L
    nx, ny, tx, ty = (np.zeros(8) for _ in range(4))
    (ix, sx), (iy, sy) = _PLANES
    nx[ix] = h * sx
    ty[ix] = dh * sx  # theta_y = dx/dz
    ny[iy] = h * sy
    tx[iy] = -dh * sy  # theta_x = -dy/dz
    return nx, ny, tx, ty


def _unit_integrals():
    """Gauss-Legendre integrals over xi of the shape rows of a unit-length element (exact for
    these cubics): N1 = int nx nx' + ny ny', T1 = int tx tx' + ty ty', R1 = int tx ty'. An
    element of length L scales each slope DOF's row by L (``_scale``) and every theta row by 1/L."""
    n1, t1, r1 = (np.zeros((8, 8)) for _ in range(3))
    for xi, w in zip(_GX, _GW):
        nx, ny, tx, ty = _shape_rows(xi, 1.0)
        n1 += w * (np.outer(nx, nx) + np.outer(ny, ny))
        t1 += w * (np.outer(tx, tx) + np.outer(ty, ty))
        r1 += w * np.outer(tx, ty)
    return n1, t1, r1


_N1, _T1, _R1 = _unit_integrals()
_SLOPE_DOFS = np.array([2, 3, 6, 7])  # theta_x, theta_y at both nodes: the Hermite slope functions carry L


def _scale(L: float) -> np.ndarray:
    """outer(s, s) with s = 1 on the translation DOFs and L on the slope DOFs."""
    s = np.ones(8)
    s[_SLOPE_DOFS] = L
    return np.outer(s, s)
