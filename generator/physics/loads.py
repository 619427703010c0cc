"""External loads on the rotor: gravity, radial load, unbalance, shaft misalignment, SI.

Shaft misalignment (eqs. 19-21, corrected). Read literally, eq. 20 divides a torque
by a micrometre-scale eccentricity that passes through zero mid-bearing, and its
cos(alpha) form leaves a force at alpha = 0. We use the dimensionally sane reading
of MODEL_NOTES: the torque T_q transmitted along an axis tilted by alpha has a
transverse component T_q sin(alpha), a bending moment that the bearing reacts across
its width l, i.e. a radial force F_m = T_q sin(alpha) / l at the misaligned journal.
It vanishes at alpha = 0 and, following eq. 21, is distributed over the 1x-4x
harmonics: F_x = F_m sum_k w_k sin(k w t), F_y = F_m sum_k w_k cos(k w t).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .assembly import LinearSystem

N_HARMONICS = 4  # shaft-speed harmonics the external loads carry (1x-4x: unbalance, misalignment)


@dataclass(frozen=True)
class Loads:
    """F(t) = constant + sum_k cos(k w t) cosine[k-1] + sin(k w t) sine[k-1], full DOFs (N)."""

    constant: np.ndarray
    cosine: np.ndarray  # (N_HARMONICS, n)
    sine: np.ndarray

    def at(self, t: float, omega: float) -> np.ndarray:
        k = np.arange(1, N_HARMONICS + 1)
        return self.constant + np.cos(k * omega * t) @ self.cosine + np.sin(k * omega * t) @ self.sine


@dataclass(frozen=True)
class Unbalance:
    """Mass unbalance m*e (kg m) at a shaft node, with phase (rad)."""

    node: int
    amount: float  # kg m
    phase: float = 0.0

    def __post_init__(self) -> None:
        if self.amount < 0:
            raise ValueError(f"unbalance must be >= 0 kg m, got {self.amount}")


@dataclass(frozen=True)
class ShaftMisalignment:
    """Axis tilt alpha (rad) at one bearing with transmitted torque T_q (N m)."""

    bearing: int  # 0-based
    angle: float  # rad
    torque: float  # N m
    harmonic_weights: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)  # eq. 21: 1x..4x

    def __post_init__(self) -> None:
        if not 0 <= self.angle <= math.radians(2.0):
            raise ValueError(f"misalignment angle must be in [0, 2] deg, got {math.degrees(self.angle):.3f}")
        if len(self.harmonic_weights) != N_HARMONICS:
            raise ValueError(f"misalignment needs {N_HARMONICS} harmonic weights (1x..4x)")

    def force_amplitude(self, bearing_width: float) -> float:
        """F_m = T_q sin(alpha) / l (N)."""
        return self.torque * math.sin(self.angle) / bearing_width


def build_loads(system: LinearSystem, omega: float, bearing_nodes, bearing_widths,
                radial_load: float, radial_load_bearing: int, radial_load_angle: float,
                unbalance: Unbalance | None, misalignment: ShaftMisalignment | None,
                gravity: bool = True) -> Loads:
    """Assemble constant and harmonic load vectors on the full (unreduced) system (N)."""
    if system.transform is not None:
        raise ValueError("build loads on the full system; a reduced one projects them itself")
    full, dofs = system.n_dof, system.shaft_node_dofs
    const = np.zeros(full)
    cos_, sin_ = np.zeros((N_HARMONICS, full)), np.zeros((N_HARMONICS, full))
    if gravity:
        const += system.gravity_load
    if radial_load:
        node = bearing_nodes[radial_load_bearing]
        const[dofs[node, 0]] += radial_load * math.cos(radial_load_angle)
        const[dofs[node, 1]] += radial_load * math.sin(radial_load_angle)
    if unbalance is not None and unbalance.amount > 0:
        f = unbalance.amount * omega**2
        ix, iy = dofs[unbalance.node, 0], dofs[unbalance.node, 1]
        # F = f (cos(wt + p), sin(wt + p))
        cos_[0, ix] += f * math.cos(unbalance.phase)
        sin_[0, ix] -= f * math.sin(unbalance.phase)
        cos_[0, iy] += f * math.sin(unbalance.phase)
        sin_[0, iy] += f * math.cos(unbalance.phase)
    if misalignment is not None and misalignment.angle > 0:
        fm = misalignment.force_amplitude(bearing_widths[misalignment.bearing])
        node = bearing_nodes[misalignment.bearing]
        for k, w in enumerate(misalignment.harmonic_weights):
            sin_[k, dofs[node, 0]] += fm * w
            cos_[k, dofs[node, 1]] += fm * w
    return Loads(const, cos_, sin_)
