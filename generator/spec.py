"""What one simulated record is made of, as parameters: rig, operating point, faults, solver;
the one-line description and the flat SI columns of a spec.

Frozen, validated where they are built (``SimulationSpec`` checks that its parts fit one
another). Apart from ``simulate.py``, which builds and integrates the model they describe, so
that planning a corpus (every run's spec) does not import the compiled kernels or numba.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .limits import check_ranges, within
from .physics.assembly import RotorModel
from .physics.bearing import RingTilt
from .physics.faults import DEFECT_KINDS, LocalDefect
from .physics.kinds import KINDS
from .physics.loads import ShaftMisalignment, Unbalance
from .rig import BearingGeometry
from .schema import canonical_label


@dataclass(frozen=True)
class Rig:
    """A physical machine: bearing geometries (one per bearing), rotor-housing model, unbalance."""

    name: str
    bearings: tuple[BearingGeometry, ...]
    rotor: RotorModel
    unbalance: Unbalance | None = None

    def __post_init__(self) -> None:
        if len(self.bearings) != len(self.rotor.bearing_nodes):
            raise ValueError(f"rig {self.name}: {len(self.bearings)} bearing geometries for "
                             f"{len(self.rotor.bearing_nodes)} bearing nodes")


@dataclass(frozen=True)
class Operating:
    """Operating point: speed (rad/s), radial load (N) on one bearing, torque (N m).
    Defaults and ranges are said once, here (``limits``); the config parser takes them."""

    speed: float = field(metadata=within(0.0, None, lo_open=True, unit="rad/s"))
    radial_load: float = field(default=0.0, metadata=within(0.0, 15e3, unit="N"))
    radial_load_bearing: int = 0  # 0-based
    radial_load_angle: float = -math.pi / 2  # rad, direction of the load on the journal
    torque: float = field(default=0.0, metadata=within(0.0, unit="N m"))  # transmitted (drives misalignment)
    gravity: bool = True
    # RMS fractional fluctuation of the cage speed (0.01 = 1 %), and its bandwidth
    cage_slip: float = field(default=0.0, metadata=within(0.0, 0.1))
    slip_bandwidth: float = field(default=20.0, metadata=within(0.0, None, lo_open=True, unit="Hz"))

    def __post_init__(self) -> None:
        check_ranges(self, "operating")

    @property
    def rpm(self) -> float:
        return self.speed * 60 / (2 * math.pi)


@dataclass(frozen=True)
class Faults:
    """Local defects, ring tilts (one per bearing or none), shaft misalignment."""

    defects: tuple[LocalDefect, ...] = ()
    tilts: tuple[RingTilt, ...] = ()
    misalignment: ShaftMisalignment | None = None

    @property
    def label(self) -> str:
        """The canonical label (``schema.canonical_label``): normal, or its parts joined by '+'."""
        parts = {KINDS[d.kind].label for d in self.defects}
        if any(t.any for t in self.tilts) or (self.misalignment and self.misalignment.angle > 0):
            parts.add("misalignment")
        return canonical_label(parts)


@dataclass(frozen=True)
class SolverSettings:
    """Output rate (Hz), record length and transient (s), internal rate, reduction.
    Defaults and ranges are said once, here (``limits``); the config parser takes them."""

    fs: float = field(default=25600.0, metadata=within(1e3, 1e6, unit="Hz"))
    duration: float = field(default=1.0, metadata=within(0.0, None, lo_open=True, unit="s"))
    transient: float = field(default=0.1, metadata=within(0.0, unit="s"))
    # Hz; chosen by the convergence study (docs/MODEL.md)
    min_internal_rate: float = field(default=153600.0, metadata=within(0.0, None, lo_open=True, unit="Hz"))
    modal_cutoff: float | None = None  # Hz; None: 1.5 x output Nyquist; <= 0: full FE model
    newton_tol: float = field(default=1e-12, metadata=within(0.0, None, lo_open=True, unit="m"))

    def __post_init__(self) -> None:
        check_ranges(self, "solver")
        # an output rate above min_internal_rate is integrated at that rate itself (oversample 1): the
        # step is then finer than the converged one; refusing it had refused every fs above 153.6 kHz

    @property
    def reduction_cutoff(self) -> float:
        """Craig-Bampton cutoff (Hz): modes above 1.5 x the output Nyquist change the
        decimated signal by < 0.05 % RMS (docs/MODEL.md), less than the time-step error."""
        return 0.75 * self.fs if self.modal_cutoff is None else self.modal_cutoff

    @property
    def oversample(self) -> int:
        return max(1, math.ceil(self.min_internal_rate / self.fs - 1e-9))


@dataclass(frozen=True)
class SimulationSpec:
    rig: Rig
    operating: Operating
    faults: Faults = Faults()
    solver: SolverSettings = SolverSettings()

    def __post_init__(self) -> None:
        nb = len(self.rig.bearings)
        if not 0 <= self.operating.radial_load_bearing < nb:
            raise ValueError(f"radial load on bearing {self.operating.radial_load_bearing + 1}, rig has {nb}")
        if self.faults.tilts and len(self.faults.tilts) != nb:
            raise ValueError(f"give one tilt per bearing ({nb}), got {len(self.faults.tilts)}")
        if self.faults.misalignment and not 0 <= self.faults.misalignment.bearing < nb:
            raise ValueError("misalignment bearing outside the rig")
        for i, d in enumerate(self.faults.defects):
            if not 0 <= d.bearing < nb:
                raise ValueError(f"defects[{i}]: {d.kind} defect on bearing {d.bearing + 1}, but the rig has {nb}")
            try:  # the kind's own geometric checks, here rather than in a worker minutes into a corpus
                KINDS[d.kind].pack(d, self.rig.bearings[d.bearing], 0.0)
            except ValueError as exc:
                raise ValueError(f"defects[{i}]: {exc}") from None

    @property
    def monitored_bearing(self) -> int:
        """Bearing whose characteristic frequencies label the record: the faulty one, else 0."""
        return self.faults.defects[0].bearing if self.faults.defects else 0


def describe(spec: SimulationSpec) -> str:
    """One line naming the configuration, for error messages and logs."""
    op = spec.operating
    parts = [f"rig={spec.rig.name}", f"label={spec.faults.label}", f"rpm={op.rpm:.1f}",
             f"load={op.radial_load:.0f}N@b{op.radial_load_bearing + 1}"]
    for d in spec.faults.defects:
        parts.append(f"{d.kind}@b{d.bearing + 1}(L={d.length * 1e3:.3f}mm,H={d.depth * 1e3:.3f}mm)")
    for b, t in enumerate(spec.faults.tilts):
        if t.any:
            parts.append(f"tilt@b{b + 1}(" + ",".join(f"{k}={math.degrees(getattr(t, k)):.3f}deg"
                         for k in ("inner_x", "inner_y", "outer_x", "outer_y")) + ")")
    if spec.faults.misalignment:
        parts.append(f"misalignment={math.degrees(spec.faults.misalignment.angle):.3f}deg")
    return " ".join(parts)


def parameter_columns(spec: SimulationSpec) -> dict[str, float]:
    """Every physical parameter of ``spec`` as flat SI columns (names carry the unit)."""
    rig, op, f = spec.rig, spec.operating, spec.faults
    g = rig.bearings[spec.monitored_bearing]
    h = rig.rotor.housings[spec.monitored_bearing]
    cols = {
        "load_n": op.radial_load, "load_bearing": op.radial_load_bearing + 1,
        "load_angle_rad": op.radial_load_angle,  # the static load's direction: the load zone's centre
        "torque_nm": op.torque, "cage_slip": op.cage_slip, "n_balls": g.n_balls, "ball_diameter_m": g.ball_diameter,
        "pitch_diameter_m": g.pitch_diameter, "contact_angle_rad": g.contact_angle,
        "radial_clearance_m": g.radial_clearance, "race_roughness_m": g.race_roughness,
        "inner_conformity": g.inner_conformity,
        "outer_conformity": g.outer_conformity, "hertz_constant": g.hertz_constant,
        "housing_mass_kg": h.mass, "housing_stiffness_n_m": h.stiffness,
        "housing_damping_n_s_m": h.damping, "housing_resonance_hz": h.natural_frequency_hz,
        "ring_damping_n_s_m": rig.rotor.ring_damping,
        "unbalance_kg_m": rig.unbalance.amount if rig.unbalance else 0.0,
    }
    for kind in DEFECT_KINDS:
        d = next((d for d in f.defects if d.kind == kind), None)  # the first; the count says how many
        cols[f"{kind}_defect_count"] = sum(x.kind == kind for x in f.defects)
        cols[f"{kind}_defect_bearing"] = d.bearing + 1 if d else 0
        cols[f"{kind}_defect_length_m"] = d.length if d else 0.0
        cols[f"{kind}_defect_depth_m"] = d.depth if d else 0.0
        cols[f"{kind}_defect_edge_radius_m"] = d.edge_radius if d else 0.0
        cols[f"{kind}_defect_roughness_m"] = d.roughness_rms if d else 0.0
        # the centre's angle: in space for the outer race (against load_angle_rad: in, beside or opposite
        # the load zone), at t = 0 on the rotating inner ring, the spot's initial phase on the ball
        cols[f"{kind}_defect_angle_rad"] = d.angle if d else 0.0
        if KINDS[kind].intermittent:
            cols[f"{kind}_defect_track_fraction"] = d.track_fraction if d else 0.0
    tilt = max(f.tilts, key=lambda t: max(abs(t.inner_x), abs(t.inner_y), abs(t.outer_x), abs(t.outer_y)),
               default=RingTilt())
    for k in ("inner_x", "inner_y", "outer_x", "outer_y"):
        cols[f"tilt_{k}_rad"] = getattr(tilt, k)
    cols["misalignment_rad"] = f.misalignment.angle if f.misalignment else 0.0
    return cols
