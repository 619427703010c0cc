"""Assembly of the linear rotor-housing system and its Craig-Bampton reduction.

Global DOFs: 4 per shaft node ``(x, y, theta_x, theta_y)`` then 2 per bearing
housing ``(x_h, y_h)``. Bearings couple shaft and housing only through the
nonlinear contact force (see ``contact.py``) and a linear ring-to-ring damper.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from ..limits import check_ranges, within
from .shaft import Disk, ShaftElement

GRAVITY = 9.80665  # m/s^2, acting along -y


@dataclass(frozen=True)
class Housing:
    """Outer ring + pedestal lumped mass on a spring-damper to ground (kg, N/m, N s/m)."""

    mass: float = field(metadata=within(0.0, None, lo_open=True, unit="kg"))
    stiffness: float = field(metadata=within(0.0, None, lo_open=True, unit="N/m"))
    damping: float = field(metadata=within(0.0, unit="N s/m"))

    def __post_init__(self) -> None:
        check_ranges(self, "housing")

    @property
    def natural_frequency_hz(self) -> float:
        return float(np.sqrt(self.stiffness / self.mass) / (2 * np.pi))


@dataclass(frozen=True)
class RotorModel:
    """Shaft elements, disks, bearing nodes and housings of one rig (SI)."""

    elements: tuple[ShaftElement, ...]
    disks: tuple[Disk, ...]
    bearing_nodes: tuple[int, ...]
    housings: tuple[Housing, ...]
    # between shaft journal and housing
    ring_damping: float = field(default=200.0, metadata=within(0.0, unit="N s/m"))
    rayleigh_alpha: float = field(default=2.0, metadata=within(0.0, unit="1/s"))  # on the shaft and disks
    rayleigh_beta: float = field(default=5e-7, metadata=within(0.0, unit="s"))

    def __post_init__(self) -> None:
        n_nodes = len(self.elements) + 1
        if len(self.bearing_nodes) != len(self.housings):
            raise ValueError("need one housing per bearing")
        for n in self.bearing_nodes:
            if not 0 <= n < n_nodes:
                raise ValueError(f"bearing node {n} outside the shaft's nodes 0..{n_nodes - 1}")
        if len(set(self.bearing_nodes)) != len(self.bearing_nodes):
            raise ValueError(f"bearing nodes must differ, got {self.bearing_nodes}")
        for d in self.disks:
            if not 0 <= d.node < n_nodes:
                raise ValueError(f"disk node {d.node} outside the shaft's nodes 0..{n_nodes - 1}")
        check_ranges(self, "rig")

    @property
    def n_nodes(self) -> int:
        return len(self.elements) + 1

    @property
    def node_positions(self) -> np.ndarray:
        """Axial node coordinates z (m) from the shaft's left end."""
        return np.concatenate([[0.0], np.cumsum([e.length for e in self.elements])])


@dataclass(frozen=True)
class LinearSystem:
    """M qdd + (C + Omega G) qd + K q = F, plus where the bearings act.

    ``coupling`` (n x 2 n_bearings) maps each bearing's relative journal-minus-housing
    displacement ``r`` to the DOFs: r = coupling^T q, and a contact force f on the
    journal enters as coupling @ f (with the reaction on the housing).
    """

    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    G: np.ndarray
    coupling: np.ndarray
    gravity_load: np.ndarray  # N, constant
    shaft_node_dofs: np.ndarray = field(repr=False)  # (n_nodes, 4) indices or -1 if reduced
    housing_dofs: np.ndarray = field(repr=False)  # (n_bearings, 2)
    transform: np.ndarray | None = field(default=None, repr=False)  # q_full = T q

    @property
    def n_dof(self) -> int:
        return self.M.shape[0]

    def dof_vector(self, full_vector: np.ndarray) -> np.ndarray:
        """Project a full-model load vector onto this system's coordinates."""
        return full_vector if self.transform is None else self.transform.T @ full_vector

    def full_rows(self, full_dofs: np.ndarray) -> np.ndarray:
        """Rows giving the listed full-model DOFs from this system's coordinates."""
        if self.transform is None:
            rows = np.zeros((len(full_dofs), self.n_dof))
            rows[np.arange(len(full_dofs)), full_dofs] = 1.0
            return rows
        return self.transform[full_dofs]


@functools.lru_cache(maxsize=8)
def _shaft_matrices(elements: tuple[ShaftElement, ...], disks: tuple[Disk, ...]):
    """M, K, G (read-only) of the shaft and disks alone, 4 DOFs per node. A corpus varies the
    housings and bearings from run to run but seldom the shaft, so a worker assembles each
    shaft once (a quarter of a run's model build)."""
    n = 4 * (len(elements) + 1)
    M, K, G = (np.zeros((n, n)) for _ in range(3))
    for e, el in enumerate(elements):
        idx = np.arange(4 * e, 4 * e + 8)
        M[np.ix_(idx, idx)] += el.mass_matrix()
        K[np.ix_(idx, idx)] += el.stiffness_matrix()
        G[np.ix_(idx, idx)] += el.gyroscopic_matrix()
    for d in disks:
        idx = np.arange(4 * d.node, 4 * d.node + 4)
        M[np.ix_(idx, idx)] += d.mass_matrix()
        G[np.ix_(idx, idx)] += d.gyroscopic_matrix()
    for a in (M, K, G):
        a.flags.writeable = False  # shared by every call with this shaft
    return M, K, G


def assemble(model: RotorModel) -> LinearSystem:
    """Assemble global M, K, C, G and the bearing coupling of ``model``."""
    n_shaft = 4 * model.n_nodes
    nb = len(model.bearing_nodes)
    n = n_shaft + 2 * nb
    M, K, G = (np.zeros((n, n)) for _ in range(3))
    for a, shaft in zip((M, K, G), _shaft_matrices(model.elements, model.disks)):
        a[:n_shaft, :n_shaft] = shaft
    C = model.rayleigh_alpha * M + model.rayleigh_beta * K  # shaft part only, so far

    shaft_node_dofs = np.arange(n_shaft).reshape(model.n_nodes, 4)
    housing_dofs = n_shaft + np.arange(2 * nb).reshape(nb, 2)
    coupling = np.zeros((n, 2 * nb))
    for b, (node, h) in enumerate(zip(model.bearing_nodes, model.housings)):
        for axis in range(2):
            s, hd = shaft_node_dofs[node, axis], housing_dofs[b, axis]
            M[hd, hd] += h.mass
            K[hd, hd] += h.stiffness
            C[hd, hd] += h.damping
            coupling[s, 2 * b + axis], coupling[hd, 2 * b + axis] = 1.0, -1.0
            # ring-to-ring damper acts on the relative velocity
            C[np.ix_([s, hd], [s, hd])] += model.ring_damping * np.array([[1, -1], [-1, 1]])

    up = np.zeros(n)
    up[shaft_node_dofs[:, 1]] = 1.0
    up[housing_dofs[:, 1]] = 1.0
    gravity = -GRAVITY * (M @ up)  # exact for a consistent mass: M times rigid translation
    return LinearSystem(M, K, C, G, coupling, gravity, shaft_node_dofs, housing_dofs)


def natural_frequencies(system: LinearSystem, spin: float = 0.0, extra_stiffness=None):
    """Damped-free eigenvalues of the linear system at spin speed ``spin`` (rad/s).

    Returns (frequencies_hz ascending, eigenvectors in displacement coordinates) of the
    undamped gyroscopic problem M qdd + spin G qd + K q = 0 (C ignored).
    """
    n = system.n_dof
    K = system.K if extra_stiffness is None else system.K + extra_stiffness
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(system.M, K), -np.linalg.solve(system.M, spin * system.G)]])
    lam, vec = np.linalg.eig(A)
    keep = lam.imag > 1e-6
    lam, vec = lam[keep], vec[:n, keep]
    order = np.argsort(lam.imag)
    return lam.imag[order] / (2 * np.pi), vec[:, order]


@functools.lru_cache(maxsize=8)
def _interior_modes(kii: bytes, kib: bytes, mii: bytes, n_i: int, n_b: int, cutoff_hz: float):
    """Static constraint modes and the fixed-interface modes below ``cutoff_hz`` (read-only),
    from the interior blocks given as bytes, so that equal blocks hit the cache: with the
    housings on the boundary the interior is the shaft alone, the same from run to run, and its
    eigenproblem was a quarter of a run's model build. Exact: equal inputs, the same result."""
    Kii = np.frombuffer(kii).reshape(n_i, n_i)
    Kib = np.frombuffer(kib).reshape(n_i, n_b)
    Mii = np.frombuffer(mii).reshape(n_i, n_i)
    psi = -np.linalg.solve(Kii, Kib)
    # K phi = w^2 M phi through the Cholesky factor M = L L^T (what LAPACK's sygv does, here in
    # numpy so that a worker needs no scipy.linalg): modes normalised to phi^T M phi = I
    L_inv = np.linalg.inv(np.linalg.cholesky(Mii))
    w2, v = np.linalg.eigh(L_inv @ Kii @ L_inv.T)
    phi = L_inv.T @ v
    phi = np.ascontiguousarray(phi[:, np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi) < cutoff_hz])
    for a in (psi, phi):
        a.flags.writeable = False  # shared by every call with these blocks
    return psi, phi


def craig_bampton(system: LinearSystem, boundary: np.ndarray, cutoff_hz: float) -> LinearSystem:
    """Reduce to the ``boundary`` DOFs plus fixed-interface modes below ``cutoff_hz``.

    Boundary DOFs stay physical (the bearing journals and housings, where contact
    forces act and sensors sit); static constraint modes make the reduction exact
    in statics, and the retained modes cover the dynamics below the cutoff.
    """
    n = system.n_dof
    boundary = np.asarray(sorted({int(b) for b in boundary}))
    interior = np.setdiff1d(np.arange(n), boundary)
    Kii = system.K[np.ix_(interior, interior)]
    Kib = system.K[np.ix_(interior, boundary)]
    Mii = system.M[np.ix_(interior, interior)]
    psi, phi = _interior_modes(Kii.tobytes(), Kib.tobytes(), Mii.tobytes(), len(interior), len(boundary),
                               float(cutoff_hz))
    nbnd, nm = len(boundary), phi.shape[1]
    T = np.zeros((n, nbnd + nm))
    T[boundary, np.arange(nbnd)] = 1.0
    T[np.ix_(interior, np.arange(nbnd))] = psi
    T[np.ix_(interior, np.arange(nbnd, nbnd + nm))] = phi
    if system.transform is not None:
        raise ValueError("system is already reduced")

    def red(A):
        return T.T @ A @ T

    # position of every full DOF among the reduced coordinates (-1: interior)
    where = -np.ones(n, dtype=int)
    where[boundary] = np.arange(nbnd)
    return LinearSystem(
        M=red(system.M), K=red(system.K), C=red(system.C), G=red(system.G),
        coupling=T.T @ system.coupling, gravity_load=T.T @ system.gravity_load,
        shaft_node_dofs=where[system.shaft_node_dofs], housing_dofs=where[system.housing_dofs],
        transform=T,
    )
