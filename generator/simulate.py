"""One simulated record: rig + operating point + faults -> decimated signals.

Builds the FE model (``physics``), starts from static equilibrium, integrates with
Newmark at an internal rate that is an integer multiple of the output rate, drops
the transient and decimates with an anti-alias FIR filter (polyphase) to ``fs``.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from .decimation import decimate
from .physics.assembly import assemble, craig_bampton
from .physics.bearing import (
    RingTilt,
    build_bearing_arrays,
    cage_slip_table,
    race_roughness_table,
    with_track_gates,
)
from .physics.loads import build_loads
from .physics.solver import SimulationDiverged, integrate
from .rig import characteristic_columns
from .spec import SimulationSpec, describe


@dataclass
class Record:
    """Decimated signals (SI) at ``fs`` Hz, and scalar metadata."""

    fs: float
    channels: dict[str, np.ndarray]
    meta: dict[str, float | str | int] = field(default_factory=dict)
    # wall s of each stage (build, setup, kernel, decimate): where a run's time goes (issue 15);
    # never stored with the signals, which stay bit-identical from run to run
    timings: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Model:
    """Everything the integrators need for one spec and seed: system, loads, bearings (with
    every seeded draw: defect and race roughness, track gates, cage slip), output DOFs, steps."""

    system: object  # LinearSystem (reduced or full)
    loads: object  # Loads, full DOFs
    bearings: object  # BearingArrays
    omega: float  # rad/s
    acc_dofs: np.ndarray  # housing (x, y) per bearing
    disp_dofs: np.ndarray  # journal (x, y) per bearing
    dt: float  # s, internal step
    n_steps: int  # internal steps: transient + record + filter tail
    n_skip: int  # output samples of transient dropped
    n_out: int  # output samples kept


def build_model(spec: SimulationSpec, seed: int = 0) -> Model:
    """Assemble, reduce and pack ``spec``: the whole model that ``simulate(spec, seed)`` runs,
    every random draw from ``seed`` (benchmarks and the reference solver use this too)."""
    rig, op, sv = spec.rig, spec.operating, spec.solver
    full = assemble(rig.rotor)
    loads = build_loads(
        full, op.speed, rig.rotor.bearing_nodes, [g.width for g in rig.bearings],
        op.radial_load, op.radial_load_bearing, op.radial_load_angle,
        rig.unbalance, spec.faults.misalignment if op.torque > 0 else None, op.gravity,
    )
    system = full
    nodes = list(rig.rotor.bearing_nodes)
    if sv.reduction_cutoff > 0:
        boundary = np.concatenate([full.shaft_node_dofs[nodes, :2].ravel(), full.housing_dofs.ravel()])
        system = craig_bampton(full, boundary, sv.reduction_cutoff)
    m = sv.oversample
    dt = 1.0 / (sv.fs * m)
    n_out = round(sv.duration * sv.fs)
    n_skip = round(sv.transient * sv.fs)
    tail = 64  # output samples simulated past the end and dropped (filter edge)
    n_steps = (n_skip + n_out + tail) * m
    tilts = spec.faults.tilts or tuple(RingTilt() for _ in rig.bearings)
    # each kind of draw has its own stream, so that turning one on leaves the others put
    bearings = build_bearing_arrays(rig.bearings, tilts, spec.faults.defects, op.speed,
                                    np.random.default_rng(seed))
    if any(g.race_roughness > 0 for g in rig.bearings):
        race = race_roughness_table(rig.bearings, np.random.default_rng([seed, 0xACE]))
        bearings = dataclasses.replace(bearings, race=race)
    if any(d.track_fraction < 1.0 for d in spec.faults.defects):
        bearings = with_track_gates(bearings, spec.faults.defects, (n_steps + 1) * dt,
                                    np.random.default_rng([seed, 0xBA11]))
    if op.cage_slip > 0:
        table, sdt = cage_slip_table(len(nodes), (n_steps + 1) * dt, rig.bearings[0].cage_ratio() * op.rpm / 60,
                                     op.cage_slip, op.slip_bandwidth, np.random.default_rng([seed, 0x511B]))
        bearings = dataclasses.replace(bearings, slip=table, slip_dt=sdt)
    return Model(system, loads, bearings, op.speed, system.housing_dofs.ravel(),
                 system.shaft_node_dofs[nodes, :2].ravel(), dt, n_steps, n_skip, n_out)


def simulate(spec: SimulationSpec, seed: int = 0, channels: tuple[str, ...] | None = None) -> Record:
    """Simulate ``spec``; every random draw (roughness) comes from ``seed``. ``channels``: decimate
    and return only these (a corpus needs one or two of the ten; decimation was a fifth of a run)."""
    rig, op, sv = spec.rig, spec.operating, spec.solver
    t0 = time.perf_counter()
    model = build_model(spec, seed)
    t1 = time.perf_counter()
    m = sv.oversample
    n_skip, n_out = model.n_skip, model.n_out
    nodes = list(rig.rotor.bearing_nodes)
    # channel -> (acc or disp, column of model.acc_dofs / disp_dofs, or the bearing for its ball load)
    layout = {}
    for b in range(len(nodes)):
        layout[f"b{b + 1}_housing_x"] = ("acc", 2 * b)
        layout[f"b{b + 1}_housing_y"] = ("acc", 2 * b + 1)
    for b in range(len(nodes)):
        layout[f"b{b + 1}_shaft_x"] = ("disp", 2 * b)
        layout[f"b{b + 1}_shaft_y"] = ("disp", 2 * b + 1)
        layout[f"b{b + 1}_ball_load_max"] = ("load", b)
    if channels is not None:
        unknown = [c for c in channels if c not in layout]
        if unknown:
            raise ValueError(f"no channel {unknown[0]!r} on this rig (has {', '.join(layout)})")
        layout = {c: layout[c] for c in channels}
    # the kernel records only the DOFs a kept channel reads: each recorded column is a stream at the
    # internal rate (1.2 MB per simulated s), and a corpus keeps one or two of the eight; the state,
    # and so every record, is the same whichever are recorded
    acc_cols = sorted({col for kind, col in layout.values() if kind == "acc"})
    disp_cols = sorted({col for kind, col in layout.values() if kind == "disp"})
    try:
        traj = integrate(model.system, model.loads, model.bearings, op.speed, model.dt, model.n_steps,
                         model.acc_dofs[acc_cols], model.disp_dofs[disp_cols], newton_tol=sv.newton_tol)
    except SimulationDiverged as exc:
        raise SimulationDiverged(f"{exc}; configuration: {describe(spec)}, seed {seed}") from None
    t2 = time.perf_counter()

    recorded = {"acc": (traj.acceleration, acc_cols), "disp": (traj.displacement, disp_cols)}
    channels = {}
    for name, (kind, col) in layout.items():  # only the kept samples, straight from the record
        if kind == "load":
            x, j = traj.ball_load_max, col
        else:
            x, j = recorded[kind][0], recorded[kind][1].index(col)
        channels[name] = decimate(x[:, j], m, n_skip, n_out) if m > 1 else x[n_skip:n_skip + n_out, j].copy()
    geom = rig.bearings[spec.monitored_bearing]
    meta = {"fs_hz": float(sv.fs), "rpm": op.rpm, **characteristic_columns(geom, op.rpm),
            "label": spec.faults.label, "seed": int(seed),
            "internal_rate_hz": float(sv.fs * m), "newton_iterations_max": traj.newton_iterations_max}
    for b in range(len(nodes)):
        meta[f"b{b + 1}_ball_load_peak_n"] = float(traj.ball_load_max[n_skip * m:(n_skip + n_out) * m, b].max())
    t3 = time.perf_counter()
    return Record(sv.fs, channels, meta, {"build_s": t1 - t0, "setup_s": t2 - t1 - traj.kernel_s,
                                          "kernel_s": traj.kernel_s, "decimate_s": t3 - t2})
