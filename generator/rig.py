"""Rolling-bearing geometry, Hertz contact constants and characteristic frequencies.

Ground-floor contract shared by the physics, the sampler, the importers and the
learning code. Everything is SI: metres, radians, newtons, hertz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .limits import check_ranges, within

HERTZ_BALL = 1.5  # load-deflection exponent of a point (ball) contact
HERTZ_ROLLER = 10.0 / 9.0  # line (roller) contact, Palmgren


@dataclass(frozen=True)
class BearingGeometry:
    """Deep-groove ball (or roller) bearing geometry, SI units.

    ``radial_clearance`` is the paper's ``c0`` (m): the radial play between the ball
    and the two raceways at zero load, ``R_b - r_b - d``. A negative value is a
    preload (every ball in contact at rest, a 360 degree load zone).
    """

    n_balls: int
    ball_diameter: float  # m
    pitch_diameter: float  # m
    contact_angle: float = field(default=0.0, metadata=within(0.0, math.radians(60), hi_open=True, unit="rad"))
    # f_i, f_o = groove radius / ball diameter
    inner_conformity: float = field(default=0.52, metadata=within(0.5, 0.6, lo_open=True, hi_open=True))
    outer_conformity: float = field(default=0.53, metadata=within(0.5, 0.6, lo_open=True, hi_open=True))
    radial_clearance: float = 5e-6  # m (c0)
    width: float = field(default=0.01, metadata=within(0.0, None, lo_open=True, unit="m"))  # misalignment lever arm
    youngs_modulus: float = field(default=208e9, metadata=within(0.0, None, lo_open=True, unit="Pa"))
    poisson_ratio: float = field(default=0.3, metadata=within(0.0, 0.5, hi_open=True))
    hertz_exponent: float = HERTZ_BALL
    hertz_constant_override: float | None = field(default=None, metadata=within(0.0, None, lo_open=True,
                                                                                unit="N/m^n"))  # computed when None
    # m RMS, distributed roughness of both raceways (surface finish)
    race_roughness: float = field(default=0.0, metadata=within(0.0, 5e-6, unit="m"))

    def __post_init__(self) -> None:
        if self.n_balls < 3:
            raise ValueError(f"bearing.n_balls must be >= 3, got {self.n_balls}")
        if not 0 < self.ball_diameter < self.pitch_diameter:
            raise ValueError(
                "bearing geometry needs 0 < ball_diameter < pitch_diameter, got "
                f"ball_diameter={self.ball_diameter} m, pitch_diameter={self.pitch_diameter} m"
            )
        check_ranges(self, "bearing")
        # neighbouring balls' centres lie D sin(pi / n) apart on the pitch circle: less than a diameter
        # and they would overlap (a full-complement bearing has them just touching)
        if self.pitch_diameter * math.sin(math.pi / self.n_balls) < self.ball_diameter:
            most = max(k for k in range(3, self.n_balls + 1)
                       if self.pitch_diameter * math.sin(math.pi / k) >= self.ball_diameter)
            raise ValueError(
                f"bearing.n_balls = {self.n_balls} balls of {self.ball_diameter} m do not fit on a "
                f"{self.pitch_diameter} m pitch circle (they would overlap): at most {most}")
        if abs(self.radial_clearance) > 0.05 * self.ball_diameter:
            raise ValueError(
                f"bearing.radial_clearance {self.radial_clearance} m is implausible "
                f"for a {self.ball_diameter} m ball (|c0| must be < 5 % of it)"
            )
        if self.hertz_exponent not in (HERTZ_BALL, HERTZ_ROLLER):
            raise ValueError(f"bearing.hertz_exponent must be 1.5 or 10/9, got {self.hertz_exponent}")

    @classmethod
    def from_raceway_radii(
        cls, n_balls: int, inner_raceway_radius: float, outer_raceway_radius: float,
        radial_clearance: float, **kw,
    ) -> BearingGeometry:
        """Build from the paper's raceway radii (Table 2): d = R_b - r_b - c0, D = r_b + R_b."""
        d = outer_raceway_radius - inner_raceway_radius - radial_clearance
        return cls(n_balls=n_balls, ball_diameter=d,
                   pitch_diameter=inner_raceway_radius + outer_raceway_radius,
                   radial_clearance=radial_clearance, **kw)

    # --- raceway geometry -------------------------------------------------------
    @property
    def ball_radius(self) -> float:
        return 0.5 * self.ball_diameter

    @property
    def inner_raceway_radius(self) -> float:
        """Groove-bottom radius of the inner ring, r_b in eqs. 1, 8 and 16 (m)."""
        return 0.5 * (self.pitch_diameter - self.ball_diameter - self.radial_clearance)

    @property
    def outer_raceway_radius(self) -> float:
        """Groove-bottom radius of the outer ring, R_b in eqs. 1, 12 and 16 (m)."""
        return 0.5 * (self.pitch_diameter + self.ball_diameter + self.radial_clearance)

    @property
    def inner_tilt_lever(self) -> float:
        """rho_i = r_b + f_i d_b, radius of the inner groove curvature centre (m)."""
        return self.inner_raceway_radius + self.inner_conformity * self.ball_diameter

    @property
    def outer_tilt_lever(self) -> float:
        """rho_o = R_b - f_o d_b, radius of the outer groove curvature centre (m)."""
        return self.outer_raceway_radius - self.outer_conformity * self.ball_diameter

    @property
    def curvature_centre_offset(self) -> float:
        """a0 = (f_i + f_o - 1) d_b, distance between groove centres at contact (m)."""
        return (self.inner_conformity + self.outer_conformity - 1.0) * self.ball_diameter

    # --- contact stiffness --------------------------------------------------------
    @property
    def hertz_constant(self) -> float:
        """Ball-to-both-races load-deflection constant c_b in Q = c_b delta^n (N/m^n)."""
        if self.hertz_constant_override is not None:
            return self.hertz_constant_override
        if self.hertz_exponent == HERTZ_ROLLER:
            return _roller_constant(self.width)
        return ball_hertz_constant(self)

    # --- kinematics -------------------------------------------------------------
    @property
    def _dc(self) -> float:
        return self.ball_diameter / self.pitch_diameter * math.cos(self.contact_angle)

    def cage_ratio(self) -> float:
        """FTF / f_r: cage speed over shaft speed for a rotating inner ring (eq. 16)."""
        return 0.5 * (1.0 - self._dc)

    def characteristic_orders(self) -> dict[str, float]:
        """Characteristic frequencies as multiples of the shaft frequency."""
        ftf = self.cage_ratio()
        return {
            "shaft": 1.0,
            "ftf": ftf,
            "bpfo": self.n_balls * ftf,
            "bpfi": 0.5 * self.n_balls * (1.0 + self._dc),
            "bsf": self.pitch_diameter / (2 * self.ball_diameter) * (1.0 - self._dc**2),
        }

    def characteristic_frequencies(self, shaft_hz: float) -> dict[str, float]:
        """Shaft, FTF, BPFO, BPFI, BSF in Hz at ``shaft_hz`` (Hz)."""
        return {k: v * shaft_hz for k, v in self.characteristic_orders().items()}


def characteristic_columns(geometry: BearingGeometry, rpm):
    """The storage-contract scalar columns: shaft_hz, ftf_hz, bpfo_hz, bpfi_hz, bsf_hz (Hz) at ``rpm``, a
    number or an array of them (one per window: a drifting shaft's)."""
    freqs = geometry.characteristic_frequencies(rpm / 60.0)
    return {f"{k}_hz": v for k, v in freqs.items()}


def ball_hertz_constant(g: BearingGeometry) -> float:
    """Hertz constant of a ball between both races, in series (N/m^1.5).

    Each contact uses the Hamrock-Brewe (1983) closed-form approximations of the
    elliptic integrals; the two contacts add deflections: K = (K_i^-2/3 + K_o^-2/3)^-3/2.
    """
    rb = g.ball_radius
    e_eff = g.youngs_modulus / (1.0 - g.poisson_ratio**2)  # E' for two equal bodies
    cos_a = math.cos(g.contact_angle)
    # rolling-direction radius of each raceway at the contact point
    r_in = (0.5 * g.pitch_diameter - rb * cos_a) / cos_a
    r_out = (0.5 * g.pitch_diameter + rb * cos_a) / cos_a
    k_in = _point_contact_constant(
        rx=1.0 / (1.0 / rb + 1.0 / r_in),
        ry=1.0 / (1.0 / rb - 1.0 / (g.inner_conformity * g.ball_diameter)),
        e_eff=e_eff,
    )
    k_out = _point_contact_constant(
        rx=1.0 / (1.0 / rb - 1.0 / r_out),
        ry=1.0 / (1.0 / rb - 1.0 / (g.outer_conformity * g.ball_diameter)),
        e_eff=e_eff,
    )
    return (k_in ** (-2.0 / 3.0) + k_out ** (-2.0 / 3.0)) ** (-1.5)


def _point_contact_constant(rx: float, ry: float, e_eff: float) -> float:
    """K in Q = K delta^1.5 for one elliptical contact (Hamrock & Brewe 1983)."""
    ratio = max(ry / rx, rx / ry)  # alpha_r >= 1
    r_eff = 1.0 / (1.0 / rx + 1.0 / ry)
    k = 1.0339 * ratio**0.6360  # ellipticity
    eps = 1.0003 + 0.5968 / ratio  # complete elliptic integral of the 2nd kind
    f1 = 1.5277 + 0.6023 * math.log(ratio)  # ... of the 1st kind
    return math.pi * k * e_eff * math.sqrt(eps * r_eff / 4.5) / f1**1.5


def _roller_constant(roller_length: float) -> float:
    """Palmgren line contact, two contacts in series: Q = K delta^(10/9) (SI)."""
    l_mm = roller_length * 1e3
    k_mm = (l_mm**0.8 / 3.84e-5) ** (10.0 / 9.0)  # N/mm^(10/9), one contact
    k_mm /= 2.0 ** (10.0 / 9.0)  # two equal contacts share the deflection
    return k_mm * 1000.0 ** (10.0 / 9.0)
