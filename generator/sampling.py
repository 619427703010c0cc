"""Corpus configs -> a deterministic list of run plans (what to simulate, with which seed).

A corpus config names a rig, the classes and how many windows, and *ranges* for
everything that is randomised: rig parameters (domain randomisation), operating
conditions, fault severities and the measurement chain. Each run draws its values
from its own child of ``numpy.random.SeedSequence(seed).spawn(n_runs)``, so a plan
depends only on the config and the seed, never on the number of workers.

Ranges: ``[min, max]`` is uniform, ``{min = a, max = b, log = true}`` log-uniform,
``{choices = [a, b, c]}`` one of the values, a number is fixed. Each drawn run becomes a simulation config dict (user units) that
goes through the same validated parser as ``rotorfault simulate``.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from .config import (
    _REQUIRED,
    RPM_RANGE,
    ConfigError,
    _Section,
    parse_simulation,
    reject_non_finite,
    resolve_rig,
    with_bearing,
)
from .limits import config_spec, is_number, is_whole
from .physics.faults import DEFECT_KINDS
from .physics.kinds import KINDS
from .rig import characteristic_columns
from .schema import UNITS, canonical_label
from .sensors import Measurement
from .spec import Operating, SimulationSpec, SolverSettings

MISALIGNMENT_KINDS = ("inner_tilt", "outer_tilt", "shaft")
CHANNELS = ("b1_housing_x", "b1_housing_y", "b2_housing_x", "b2_housing_y")

MAX_SPALLS = 8  # severity.<kind>.spalls: at most this many defects of one kind, all on the first one's bearing
DEFAULT_SEVERITY = {  # each defect kind's from its module (physics/kinds), then misalignment
    # spalls: 1 (one local defect) unless a config asks for extended, distributed damage
    **{name: {**dict(kind.severity), "spalls": 1} for name, kind in KINDS.items()},
    "misalignment": {"kinds": list(MISALIGNMENT_KINDS), "tilt_deg": [0.05, 0.3],
                     "angle_deg": [0.05, 0.3], "bearing": 1},
}
# what healthy machines show besides their bearing: measurement config key -> Measurement field
# (drawn in this order, after the rest of the measurement chain)
MACHINE_BACKGROUND = (("shaft_harmonics_ms2", "shaft_harmonics"), ("rub_impacts_ms2", "rub_impacts"),
                      ("ball_pass_modulation", "ball_pass_modulation"), ("impulse_rate_hz", "impulse_rate_hz"),
                      ("impulse_ms2", "impulse_amplitude"), ("background_resonances", "background_resonances"),
                      ("line_sidebands", "line_sidebands"), ("modulation_harmonics", "modulation_harmonics"),
                      ("other_source_modulation", "other_source_modulation"), ("rub_relative", "rub_relative"))
# what a quiet machine lacks (``measurement.quiet_share`` of the runs): every envelope line of its own,
# the shaft-rate modulation of the floor included; its floor, resonances and random impacts stay
QUIET = ("noise_modulation", "shaft_harmonics", "rub_impacts", "rub_relative", "ball_pass_modulation", "modulation_harmonics",
         "other_source_modulation")
# the shaft orders at which another rotating part's lone envelope line is drawn (a belt below 1x, a
# second shaft or a fan at any ratio): ``measurement.other_source_order``
OTHER_SOURCE_ORDER = [0.3, 20.0]
RIG_RANGES = ("radial_clearance_um", "race_roughness_um", "inner_conformity", "outer_conformity", "housing_mass_kg",
              "housing_resonance_hz", "housing_damping_ratio", "ring_damping_n_s_m", "unbalance_kg_m",
              "rotating_load_ratio")


@dataclass(frozen=True)
class RunPlan:
    """One run of a corpus: its identity, spec, measurement chain and windows."""

    index: int
    run_id: str
    label: str
    spec: SimulationSpec
    measurement: Measurement
    seed: int  # physics seed (roughness), also the ``seed`` column
    noise_seed: int
    n_windows: int
    window_length: int
    hop: int
    channels: tuple[str, ...]
    params: dict  # sampled values as SI columns


@dataclass(frozen=True)
class CorpusPlan:
    config: dict  # resolved config (what the manifest records)
    config_hash: str
    runs: tuple[RunPlan, ...]
    runs_per_shard: int
    warnings: tuple[str, ...] = ()  # said before any simulation (e.g. fault lines above Nyquist)

    @property
    def n_windows(self) -> int:
        return sum(r.n_windows for r in self.runs)

    @property
    def n_shards(self) -> int:
        return math.ceil(len(self.runs) / self.runs_per_shard)


def config_hash(config: dict) -> str:
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()


def apply_cli_overrides(config: dict, *, rig=None, bearing=None, rpm=None, load_n=None, fs=None, classes=None,
                        windows=None, window_length=None, window_revolutions=None, seed=None) -> dict:
    """The ``generate`` command-line overrides, written into the config before validation. A
    window length replaces windows in revolutions (and the reverse), hop included."""
    c = copy.deepcopy(config)
    if rig is not None:
        c["rig"] = rig
    if bearing is not None:  # a preset's name or a table; the rig's own bearing gives way in plan_corpus
        c["bearing"] = bearing
    if rpm is not None:
        c.setdefault("operating", {})["rpm"] = _parse_range(rpm, "--rpm")
    if load_n is not None:
        c.setdefault("operating", {})["load_n"] = _parse_range(load_n, "--load-n")
    if fs is not None:
        c.setdefault("measurement", {})["fs_hz"] = fs
    if classes is not None:
        c["classes"] = [x.strip() for x in classes.split(",") if x.strip()]
    if windows is not None:
        c["windows"] = windows
    if window_length is not None and window_revolutions is not None:
        raise ConfigError("--window-length and --window-revolutions exclude each other")
    for value, key, replaced in ((window_length, "length", ("revolutions", "hop_revolutions")),
                                 (window_revolutions, "revolutions", ("length", "hop", "hop_revolutions"))):
        if value is not None:
            w = c.setdefault("window", {})
            for old in replaced:
                w.pop(old, None)
            w[key] = value
    if seed is not None:
        c["seed"] = seed
    return c


def plan_corpus(config: dict, base_dir=None) -> CorpusPlan:
    """Validate a corpus config (every key) and draw all runs."""
    config = reject_non_finite(copy.deepcopy(config))
    if "rig" not in config:
        raise ConfigError("missing key 'rig' (a preset name, a rig TOML path or a table)")
    config["rig"] = resolve_rig(config["rig"], base_dir)
    if "bearing" in config:  # the user's bearing on the rig's structure (with_bearing)
        config["rig"] = with_bearing(config["rig"], config.pop("bearing"))
    top = _Section(config, "")
    seed = top.integer("seed", 0, lambda v: v >= 0, ">= 0")
    total = top.integer("windows", check=lambda v: v >= 1, accepted=">= 1")
    classes = _parse_classes(top.value("classes"))
    rig = top.value("rig")
    length, hop, revolutions, hop_revolutions, per_run = _parse_window(top.table("window", {}))
    runs_per_shard = top.integer("runs_per_shard", 16, lambda v: 1 <= v <= 100000, ">= 1")
    op = top.table("operating")
    ranges_op = {k: op.value(k, d) for k, d in (("rpm", _REQUIRED), ("load_n", 0.0), ("torque_nm", 0.0),
                                                ("load_bearing", 1), ("transient_s", 0.1),
                                                ("duration_s", None), ("cage_slip", 0.0))}
    op.done()
    _check_operating_bounds(ranges_op)
    ms = top.table("measurement", {})
    fs = ms.num("fs_hz", **config_spec(SolverSettings, "fs"))
    channels = tuple(ms.value("channels", ["b1_housing_y"]))
    for ch in channels:
        if ch not in CHANNELS:
            raise ConfigError(f"measurement.channels: {ch!r} is not one of {', '.join(CHANNELS)}")
    units = ms.string("units", "m/s2", choices=UNITS)
    meas_ranges = {k: ms.value(k, d) for k, d in (
        ("snr_db", None), ("noise_rms_ms2", None), ("noise_modulation", 0.0), ("pink_fraction", 0.0),
        ("sensor_gain", 1.0),
        ("sensor_resonance_hz", 0.0), ("sensor_q", 20.0), ("line_hz", 50.0),
        ("line_amplitude_ms2", 0.0), ("gear_teeth", 0), ("gear_tone_ms2", 0.0),
        *((key, 0.0) for key, _ in MACHINE_BACKGROUND), ("other_source_order", OTHER_SOURCE_ORDER),
        ("quiet_share", 0.0))}
    quiet = meas_ranges["quiet_share"]
    if not is_number(quiet) or not 0 <= quiet <= 1:  # is_number refuses a bool
        raise ConfigError(f"measurement.quiet_share = {quiet!r}: give the share of runs (a number in 0-1) whose "
                          "machine has no envelope line of its own")
    bounds = _range_bounds(meas_ranges["other_source_order"])
    if bounds is None or bounds[0] <= 0:  # checked where it is read, whether or not the line is on
        raise ConfigError(f"measurement.other_source_order = {meas_ranges['other_source_order']!r}: give a "
                          "number or a range of shaft orders, all > 0")
    floor = ms.table("floor_spectrum", {})  # a machine's own noise-floor shape (``--calibrate``)
    meas_ranges["floor"] = (tuple(floor.num_list("f_hz", [])), tuple(floor.num_list("amplitude", [])))
    floor.done()
    ms.done()
    top.value("calibration", None)  # what --calibrate estimated, recorded with the config
    rnd = top.table("randomise", {})
    rig_ranges = {k: v for k in RIG_RANGES if (v := rnd.value(k, None)) is not None}  # all read: a typo's hint lists them
    if "unbalance_kg_m" in rig_ranges and "rotating_load_ratio" in rig_ranges:
        raise ConfigError("randomise: give unbalance_kg_m or rotating_load_ratio, not both (both set the unbalance)")
    rnd.done()
    severity = _parse_severity(top.table("severity", {}))
    top.done()

    fixed_duration = None
    if ranges_op["duration_s"] is not None:
        fixed_duration = _fixed_number(ranges_op["duration_s"], "operating.duration_s")
    window = WindowSpec(length, hop, revolutions, hop_revolutions, per_run, fs, fixed_duration)
    if revolutions is None:
        window.samples(None)  # a fixed window that the run cannot hold is refused before any draw
    transient = _fixed_number(ranges_op["transient_s"], "operating.transient_s")
    labels = _interleave(_split(total, classes), classes, per_run)
    children = np.random.SeedSequence(seed).spawn(len(labels))
    runs = []
    for i, ((label, nw), ss) in enumerate(zip(labels, children)):
        s_par, s_phys, s_noise = ss.spawn(3)
        rng = np.random.default_rng(s_par)
        # extra spalls draw from a fourth child (spawned after the three), so that turning them on
        # leaves every other draw of every run as it was
        sim, params, (length, hop) = _draw_simulation(rng, label, rig, rig_ranges, ranges_op, severity, fs,
                                                      window, transient, lambda ss=ss: np.random.default_rng(ss.spawn(1)[0]))
        try:
            spec, _ = parse_simulation(sim)
        except ConfigError as exc:
            raise ConfigError(f"run {i} ({label}) drew an invalid configuration: {exc}") from None
        meas, mparams = _draw_measurement(rng, meas_ranges, fs, units, spec)
        phys_seed = int(s_phys.generate_state(1, np.uint32)[0])
        noise_seed = int(s_noise.generate_state(1, np.uint32)[0])
        runs.append(RunPlan(i, f"run-{seed}-{i:06d}", spec.faults.label, spec, meas, phys_seed,
                            noise_seed, nw, length, hop, channels, {**params, **mparams}))
        if i == 0:
            _check_memory(runs[0], len(labels))
            worst = worker_memory_bytes(runs[0])
        elif revolutions is not None and worker_memory_bytes(runs[-1]) > worst:  # slower runs are longer
            worst = worker_memory_bytes(runs[-1])
            _check_worker_memory(runs[-1])
    return CorpusPlan(config, config_hash(config), tuple(runs), runs_per_shard, _nyquist_warnings(runs, fs))


def _parse_window(w: _Section):
    """``[window]``: (length, hop, revolutions, hop_revolutions, per_run); a window is either a
    number of samples or a number of shaft revolutions (its sample count follows each run's speed)."""
    revolutions = w.num("revolutions", None, lambda v: 1 <= v <= 10000, "1 - 10000 shaft revolutions")
    if revolutions is None:
        length = w.integer("length", 4096, lambda v: 64 <= v <= 2**20, "64 - 1048576 samples")
        hop = w.integer("hop", length, lambda v: v >= 1, ">= 1 sample")
        hop_revolutions = None
    else:
        for key in ("length", "hop"):
            if key in w.data:
                raise ConfigError(f"window.{key} and window.revolutions exclude each other: windows are "
                                  "either a number of samples or a number of shaft revolutions")
        hop_revolutions = w.num("hop_revolutions", revolutions, lambda v: v > 0, "> 0 revolutions")
        length = hop = None
    per_run = w.integer("per_run", 4, lambda v: 1 <= v <= 10000, "1 - 10000")
    w.done()
    return length, hop, revolutions, hop_revolutions, per_run


def _parse_severity(sev: _Section) -> dict:
    """``[severity.<kind>]`` over the defaults (each defect kind's own, and misalignment's)."""
    severity = copy.deepcopy(DEFAULT_SEVERITY)
    for comp in list(sev.data):
        if comp not in DEFAULT_SEVERITY:
            raise ConfigError(f"unknown key severity.{comp} (accepted: {', '.join(DEFAULT_SEVERITY)})")
        s = _Section(sev.value(comp), f"severity.{comp}")
        for k in s.data:
            if k not in DEFAULT_SEVERITY[comp]:
                raise ConfigError(f"unknown key severity.{comp}.{k} (accepted: {', '.join(DEFAULT_SEVERITY[comp])})")
            severity[comp][k] = s.value(k)
        s.done()
        if "spalls" in severity[comp]:  # checked here, not only when a run of that kind is drawn
            _draw_count(np.random.default_rng(0), severity[comp]["spalls"], f"severity.{comp}.spalls")
    sev.done()
    return severity


def _interleave(counts: dict, classes, per_run: int) -> list[tuple[str, int]]:
    """(label, windows) per run, classes interleaved so that shards mix them, deterministically."""
    labels, total = [], sum(counts.values())
    runs_of = {c: math.ceil(n / per_run) for c, n in counts.items()}
    if sum(runs_of.values()) > MAX_RUNS:
        raise ConfigError(f"windows = {total} with window.per_run = {per_run} is {sum(runs_of.values())} runs; "
                          f"a plan holds at most {MAX_RUNS} (about {MAX_RUNS * PLAN_BYTES_PER_RUN / 1e9:.0f} GB "
                          "of plan in memory): split the corpus, or raise per_run")
    left = dict(counts)
    for r in range(max(runs_of.values(), default=0)):
        for c in classes:
            if r < runs_of[c]:
                labels.append((c, min(per_run, left[c])))
                left[c] -= min(per_run, left[c])
    return labels


MAX_RUNS = 2_000_000
PLAN_BYTES_PER_RUN = 12_000  # a drawn RunPlan in memory, measured (pickle size x ~2)
WORKER_BASE_BYTES = 400e6  # a worker's interpreter, numpy/scipy/numba and compiled kernels
BYTES_PER_INTERNAL_STEP = 240  # solver rows (10 float64) + the decimation copies, measured on cwru_6205
DIAGNOSER_HARMONICS = 3  # the envelope readers use the fault lines up to their 3rd harmonic


def available_memory_bytes() -> float:
    """Memory this machine can still give (MemAvailable), or its total where that is unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return float("inf")


def worker_memory_bytes(run: RunPlan) -> float:
    """Estimated peak memory of one worker simulating ``run`` (its duration and transient at the
    internal rate)."""
    return simulation_memory_bytes(run.spec)


def simulation_memory_bytes(spec) -> float:
    """Estimated peak memory of a process simulating ``spec`` (a ``SimulationSpec``: its duration
    and transient at the internal rate, every channel recorded)."""
    sv = spec.solver
    steps = (sv.duration + sv.transient) * sv.fs * sv.oversample
    return WORKER_BASE_BYTES + BYTES_PER_INTERNAL_STEP * steps


def _check_memory(first: RunPlan, n_runs: int) -> None:
    """Refuse, with the estimate, a run too long for one worker or a plan too big to hold."""
    import pickle

    have = _check_worker_memory(first)
    need = 2 * len(pickle.dumps(first)) * n_runs
    if need > 0.5 * have:
        raise ConfigError(f"the plan of {n_runs} runs needs about {need / 2**30:.1f} GiB in memory, more than "
                          f"half of the {have / 2**30:.1f} GiB available: split the corpus into several")


def _check_worker_memory(run: RunPlan) -> float:
    """Refuse a run too long for one worker; returns the memory available (bytes)."""
    simulated = run.spec.solver.duration + run.spec.solver.transient
    return _check_memory_for(run.spec, f"run {run.index} simulates {simulated:.1f} s (window length or revolutions, "
                             f"hop and per_run at {run.spec.operating.rpm:.0f} rpm), which", " in a worker",
                             "use shorter windows or fewer windows per run")


def check_simulation_memory(spec) -> float:
    """Refuse one record (``simulate``) too long for this machine's memory; returns the memory
    available (bytes)."""
    sv = spec.solver
    return _check_memory_for(spec, f"simulating {sv.duration + sv.transient:g} s at the internal rate "
                             f"({sv.fs * sv.oversample:.0f} Hz)", "", "a shorter measurement.duration_s")


def _check_memory_for(spec, what: str, where: str, advice: str) -> float:
    """Refuse, with the estimate, a simulation of ``spec`` that needs more memory than this machine
    has available (``what`` it is, ``where`` it runs, ``advice``); returns the memory available."""
    have = available_memory_bytes()
    need = simulation_memory_bytes(spec)
    if need > have:
        raise ConfigError(f"{what} needs about {need / 2**30:.1f} GiB{where}; this machine has "
                          f"{have / 2**30:.1f} GiB available: {advice}")
    return have


def _nyquist_warnings(runs, fs: float) -> tuple[str, ...]:
    """Fault lines (with the harmonics the diagnosers read) that the output rate cannot carry."""
    nyq, worst = fs / 2, {}
    for r in runs:
        cols = characteristic_columns(r.spec.rig.bearings[r.spec.monitored_bearing], r.spec.operating.rpm)
        for key in ("bpfo_hz", "bpfi_hz", "bsf_hz"):
            worst[key] = max(worst.get(key, 0.0), DIAGNOSER_HARMONICS * cols[key])
    over = {k: v for k, v in worst.items() if v > nyq}
    if not over:
        return ()
    return (f"at fs = {fs:g} Hz (Nyquist {nyq:g} Hz) the fault lines up to their {DIAGNOSER_HARMONICS}rd harmonic "
            "do not fit: " + ", ".join(f"{DIAGNOSER_HARMONICS} x {k[:-3].upper()} up to {v:.0f} Hz"
                                       for k, v in over.items())
            + "; raise measurement.fs_hz or lower operating.rpm",)



def _copy_tables(x):
    """A copy of a config's tables and lists, sharing the values in them (numbers and strings are
    never changed in place): what ``copy.deepcopy`` gives here, at a third of its cost per run."""
    if isinstance(x, dict):
        return {k: _copy_tables(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_copy_tables(v) for v in x]
    return x


def _draw(rng, value, key):
    """Draw one value from a range spec (see module doc)."""
    kind = type(value)
    if kind is float or kind is int:  # the common cases first, as below (a plan draws ~40 per run)
        return float(value)
    if kind is list and len(value) == 2 and type(value[0]) in (int, float) and type(value[1]) in (int, float):
        return _uniform(rng, value, key)
    if isinstance(value, bool):
        raise ConfigError(f"{key} must be a number or a range, got {value!r}")
    if is_number(value):  # a numpy scalar from a dict config, as _range_bounds reads it
        return float(value)
    if isinstance(value, list):
        if len(value) != 2 or not all(is_number(v) for v in value):
            raise ConfigError(f"{key} must be a number or [min, max], got {value!r}")
        return _uniform(rng, value, key)
    if isinstance(value, dict) and "choices" in value:
        s = _Section(value, key)
        choices = s.num_list("choices")
        s.done()
        if not choices:
            raise ConfigError(f"{key}.choices must not be empty")
        return float(choices[int(rng.integers(len(choices)))])
    if isinstance(value, dict):
        s = _Section(value, key)
        lo, hi = s.num("min"), s.num("max")
        log = s.boolean("log", False)
        s.done()
        if lo > hi:
            raise ConfigError(f"{key}: range min {lo} > max {hi}")
        if log:
            if lo <= 0:
                raise ConfigError(f"{key}: a log range needs min > 0")
            return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
        return float(rng.uniform(lo, hi))
    raise ConfigError(f"{key} must be a number, [min, max] or {{min, max, log}}, got {value!r}")


def _uniform(rng, value, key) -> float:
    """A uniform draw from ``[min, max]`` (two numbers); the value itself where they are equal."""
    lo, hi = float(value[0]), float(value[1])
    if lo > hi:
        raise ConfigError(f"{key}: range min {lo} > max {hi}")
    return float(rng.uniform(lo, hi)) if hi > lo else lo


def _range_bounds(value) -> tuple[float, float] | None:
    """(least, greatest) value a range spec can draw; None where it is malformed (``_draw`` says how)."""
    if is_number(value):
        return float(value), float(value)
    if isinstance(value, list) and len(value) == 2 and all(is_number(v) for v in value):
        return float(min(value)), float(max(value))
    if isinstance(value, dict):
        ends = value.get("choices") if "choices" in value else [value.get("min"), value.get("max")]
        if isinstance(ends, list) and ends and all(is_number(v) for v in ends):
            return float(min(ends)), float(max(ends))
    return None


def _check_operating_bounds(ranges: dict) -> None:
    """Each operating range within what a run accepts, at both ends, before any draw: a negative
    load range had surfaced as a negative unbalance drawn from it (rotating_load_ratio x load)."""
    for key, field_name in (("load_n", "radial_load"), ("torque_nm", "torque"), ("cage_slip", "cage_slip")):
        bounds = _range_bounds(ranges[key])
        spec = config_spec(Operating, field_name)
        if bounds is not None and not all(spec["check"](v) for v in bounds):
            raise ConfigError(f"operating.{key} = {ranges[key]!r} reaches outside what a run accepts "
                              f"({spec['accepted']})")
    bounds = _range_bounds(ranges["rpm"])
    if bounds is not None and not RPM_RANGE[0] <= bounds[0] <= bounds[1] <= RPM_RANGE[1]:
        raise ConfigError(f"operating.rpm = {ranges['rpm']!r} reaches outside what a run accepts "
                          f"({RPM_RANGE[0]}-{RPM_RANGE[1]} rpm)")


def _parse_range(text: str, flag: str) -> list[float]:
    try:
        parts = [float(p) for p in str(text).split(":")]
    except ValueError:
        raise ConfigError(f"{flag} expects MIN:MAX (or one number), got {text!r}") from None
    if not all(math.isfinite(p) for p in parts):
        raise ConfigError(f"{flag} expects finite numbers, got {text!r}")
    if len(parts) == 1:
        parts = parts * 2
    if len(parts) != 2 or parts[0] > parts[1]:
        raise ConfigError(f"{flag} expects MIN:MAX with MIN <= MAX, got {text!r}")
    return parts


def _fixed_number(v, key):
    if not is_number(v) or v < 0:
        raise ConfigError(f"{key} must be a number >= 0, got {v!r}")
    return float(v)


def _parse_classes(value: Any) -> dict[str, float]:
    """Class list or {class: weight} -> ordered {label: weight}; labels checked."""
    if isinstance(value, list):
        twice = sorted({c for c in value if isinstance(c, str) and value.count(c) > 1})
        if twice:  # a repeat is a typo (or a weight written as a repeat): say so, not merge it
            raise ConfigError(f"classes: {twice[0]!r} is listed twice (give weights as a table {{label = weight}})")
        value = {c: 1.0 for c in value}
    if not isinstance(value, dict) or not value:
        raise ConfigError("classes must be a non-empty list of labels or a table {label = weight}")
    out = {}
    for name, w in value.items():
        if not isinstance(name, str):
            raise ConfigError(f"classes: {name!r} is not a label")
        try:
            canonical = canonical_label(name)
        except ValueError as exc:
            raise ConfigError(f"classes: {exc}") from None
        if canonical in out:
            raise ConfigError(f"classes: {name!r} is {canonical!r} again")
        if not is_number(w) or w <= 0:
            raise ConfigError(f"classes.{name}: weight must be a number > 0, got {w!r}")
        out[canonical] = float(w)
    return out


def _split(total: int, classes: dict[str, float]) -> dict[str, int]:
    """Windows per class, proportional to weight, summing exactly to ``total``."""
    wsum = sum(classes.values())
    raw = {c: total * w / wsum for c, w in classes.items()}
    counts = {c: math.floor(v) for c, v in raw.items()}
    for c in sorted(classes, key=lambda c: raw[c] - counts[c], reverse=True)[: total - sum(counts.values())]:
        counts[c] += 1
    if any(v == 0 for v in counts.values()):
        raise ConfigError(f"windows = {total} is too few for {len(classes)} classes")
    return counts


@dataclass(frozen=True)
class WindowSpec:
    """How the windows of a run are cut: a fixed sample count (``length``, ``hop``) or a number
    of shaft revolutions (``revolutions``, ``hop_revolutions``), whose sample count follows each
    run's speed so that every window resolves the same orders, at 300 rpm as at 6000."""

    length: int | None
    hop: int | None
    revolutions: float | None
    hop_revolutions: float | None
    per_run: int
    fs: float  # Hz
    duration_s: float | None  # operating.duration_s, when fixed by the user

    def samples(self, rpm: float | None) -> tuple[int, int, float]:
        """(window length, hop) in samples and the simulated duration (s) of one run at ``rpm``."""
        if self.revolutions is None:
            length, hop = self.length, self.hop
        else:
            if not (isinstance(rpm, (int, float)) and rpm > 0):
                raise ConfigError(f"operating.rpm must be > 0 for windows in revolutions, drew {rpm!r}")
            per_rev = self.fs * 60.0 / rpm  # samples per shaft revolution
            length = round(self.revolutions * per_rev)
            hop = max(1, round(self.hop_revolutions * per_rev))
            if not 64 <= length <= 2**20:
                raise ConfigError(f"window.revolutions = {self.revolutions:g} at {rpm:.0f} rpm is {length} samples "
                                  f"at {self.fs:g} Hz (accepted: 64 - 1048576): fewer revolutions or another "
                                  "speed range")
        needed = (self.per_run - 1) * hop + length  # samples the windows of one run cover
        if self.duration_s is None:
            return length, hop, needed / self.fs
        if needed > round(self.duration_s * self.fs):
            what = (f"window.length = {length}" if self.revolutions is None
                    else f"window.revolutions = {self.revolutions:g} ({length} samples at {rpm:.0f} rpm)")
            raise ConfigError(
                f"{what} with per_run = {self.per_run}, hop = {hop} needs {needed} samples, "
                f"longer than the run (operating.duration_s = {self.duration_s} s = "
                f"{round(self.duration_s * self.fs)} samples at {self.fs:g} Hz)")
        return length, hop, self.duration_s


def _draw_defect(rng, kind: str, s: dict, key: str, d: dict) -> dict:
    """One defect of ``kind`` (``d``: its kind and bearing) with its size, place and roughness drawn
    from ``[severity.<kind>]`` ``s`` (user units)."""
    for k in ("length_mm", "depth_mm", "edge_radius_mm", "roughness_um", "angle_deg"):
        d[k] = _draw(rng, s[k], f"{key}.{k}")
    if KINDS[kind].on_ball:
        d["ball"] = int(rng.integers(0, 3))
    if KINDS[kind].intermittent:
        d["track_fraction"] = _draw(rng, s["track_fraction"], f"{key}.track_fraction")
    return d


def _draw_count(rng, value, key: str) -> int:
    """A whole number in [1, MAX_SPALLS]: fixed, ``[min, max]`` (uniform over the integers, both
    ends included) or ``{choices = [...]}``."""
    def whole(v):
        return is_whole(v) and 1 <= v <= MAX_SPALLS

    if isinstance(value, list) and len(value) == 2 and all(whole(v) for v in value) and value[0] <= value[1]:
        return int(rng.integers(value[0], value[1] + 1))
    if isinstance(value, dict) and set(value) == {"choices"} and isinstance(value["choices"], list) \
            and value["choices"] and all(whole(v) for v in value["choices"]):
        return int(value["choices"][int(rng.integers(len(value["choices"])))])
    if whole(value):
        return int(value)
    raise ConfigError(f"{key} must be a whole number of spalls in 1-{MAX_SPALLS}, [min, max] of such numbers "
                      f"or {{choices = [...]}}, got {value!r}")


def _draw_simulation(rng, label, rig, rig_ranges, op, severity, fs, window: WindowSpec, transient, spall_rng):
    """One run's simulation config (user units) and its drawn parameters, from ``rng``;
    ``spall_rng()``: the generator of extra spalls' draws (``severity.<kind>.spalls``)."""
    rig = _copy_tables(rig)
    drawn, params = {}, {}  # drawn rig values reach the rows in SI via parameter_columns
    b, h = rig.setdefault("bearing", {}), rig.setdefault("housing", {})
    for key, spec in rig_ranges.items():
        if key == "rotating_load_ratio":
            continue  # needs the drawn speed and load: drawn last, below
        v = _draw(rng, spec, f"randomise.{key}")
        drawn[key] = v
        if key in ("radial_clearance_um", "race_roughness_um", "inner_conformity", "outer_conformity"):
            b[key] = v
        elif key == "housing_mass_kg":
            h["mass_kg"] = v
        elif key == "ring_damping_n_s_m":
            rig["ring_damping_n_s_m"] = v
        elif key == "unbalance_kg_m":
            _set_unbalance(rig, v)
    if "housing_resonance_hz" in drawn:  # move the structural resonance: k = m (2 pi f)^2
        h["stiffness_n_m"] = h["mass_kg"] * (2 * math.pi * drawn["housing_resonance_hz"]) ** 2
    if "housing_damping_ratio" in drawn:
        h["damping_n_s_m"] = 2 * drawn["housing_damping_ratio"] * math.sqrt(h["stiffness_n_m"] * h["mass_kg"])
    rpm = _draw(rng, op["rpm"], "operating.rpm")
    length, hop, duration = window.samples(rpm)
    sim = {"rig": rig, "seed": 0,
           "operating": {"rpm": rpm,
                         "radial_load_n": _draw(rng, op["load_n"], "operating.load_n"),
                         "torque_nm": _draw(rng, op["torque_nm"], "operating.torque_nm"),
                         "load_bearing": int(_draw(rng, op["load_bearing"], "operating.load_bearing")),
                         "cage_slip": _draw(rng, op["cage_slip"], "operating.cage_slip")},
           "measurement": {"fs_hz": fs, "duration_s": duration, "transient_s": transient}}
    parts = label.split("+")
    defects = []
    for kind in DEFECT_KINDS:
        if KINDS[kind].label in parts:
            s = severity[kind]
            key = f"severity.{kind}"
            d = {"kind": kind, "bearing": int(_draw(rng, s["bearing"], f"{key}.bearing"))}
            defects.append(_draw_defect(rng, kind, s, key, d))
            if s["spalls"] != 1:  # a fixed single spall draws nothing: corpora without extra spalls keep their draws
                extra = spall_rng()
                for _ in range(_draw_count(extra, s["spalls"], f"{key}.spalls") - 1):
                    defects.append(_draw_defect(extra, kind, s, key, {"kind": kind, "bearing": d["bearing"]}))
    if defects:
        sim["defects"] = defects
    if "misalignment" in parts:
        s = severity["misalignment"]
        kinds = s["kinds"]
        if not isinstance(kinds, list) or not kinds or any(k not in MISALIGNMENT_KINDS for k in kinds):
            raise ConfigError(f"severity.misalignment.kinds must be a non-empty list of {MISALIGNMENT_KINDS}")
        kind = kinds[int(rng.integers(len(kinds)))]
        bearing = int(_draw(rng, s["bearing"], "severity.misalignment.bearing"))
        if kind == "shaft":
            sim["misalignment"] = {"bearing": bearing,
                                   "angle_deg": _draw(rng, s["angle_deg"], "severity.misalignment.angle_deg")}
            if sim["operating"]["torque_nm"] <= 0:
                sim["operating"]["torque_nm"] = 5.0  # misalignment loads need a transmitted torque
        else:
            ring = kind.split("_")[0]
            tilt = _draw(rng, s["tilt_deg"], "severity.misalignment.tilt_deg")
            direction = rng.uniform(0, 2 * math.pi)
            sim["tilts"] = [{"bearing": bearing, f"{ring}_x_deg": tilt * math.cos(direction),
                             f"{ring}_y_deg": tilt * math.sin(direction)}]
        params["misalignment_kind"] = kind
    else:
        params["misalignment_kind"] = ""
    if "rotating_load_ratio" in rig_ranges:
        # an unbalance whose force m e omega^2 is the drawn fraction of the radial load: what makes a
        # stationary (outer-race) defect's impacts swell and fade once per revolution on a lightly
        # loaded real rig; drawn last, so configs without it keep their draws
        ratio = _draw(rng, rig_ranges["rotating_load_ratio"], "randomise.rotating_load_ratio")
        if ratio < 0:
            raise ConfigError(f"randomise.rotating_load_ratio must be >= 0, drew {ratio}")
        omega = 2 * math.pi * rpm / 60.0
        _set_unbalance(rig, ratio * sim["operating"]["radial_load_n"] / omega**2)
    return sim, params, (length, hop)


def _set_unbalance(rig: dict, amount_kg_m: float) -> None:
    """The rig's unbalance set to ``amount_kg_m`` (kg m), at its own node, or at the first
    bearing's where the rig has none."""
    rig.setdefault("unbalance", {"node": rig.get("shaft", {}).get("bearing_nodes", [0])[0]})
    rig["unbalance"]["amount_kg_m"] = amount_kg_m


def _draw_measurement(rng, r, fs, units, spec):
    shaft_hz = spec.operating.rpm / 60.0
    snr = None if r["snr_db"] is None else _draw(rng, r["snr_db"], "measurement.snr_db")
    noise = 0.0 if r["noise_rms_ms2"] is None else _draw(rng, r["noise_rms_ms2"], "measurement.noise_rms_ms2")
    teeth = round(_draw(rng, r["gear_teeth"], "measurement.gear_teeth"))
    tone = _draw(rng, r["gear_tone_ms2"], "measurement.gear_tone_ms2")
    tones = () if teeth <= 0 or tone <= 0 else (teeth * shaft_hz, (teeth - 1) * shaft_hz, (teeth + 1) * shaft_hz)
    amps = () if not tones else (tone, tone / 3, tone / 3)
    m = {"fs": fs, "gain": _draw(rng, r["sensor_gain"], "measurement.sensor_gain"),
             "resonance_hz": _draw(rng, r["sensor_resonance_hz"], "measurement.sensor_resonance_hz"),
             "resonance_q": _draw(rng, r["sensor_q"], "measurement.sensor_q"),
             "noise_rms": noise, "snr_db": snr, "shaft_hz": shaft_hz,
             "noise_modulation": _draw(rng, r["noise_modulation"], "measurement.noise_modulation"),
             "pink_fraction": _draw(rng, r["pink_fraction"], "measurement.pink_fraction"),
             "line_hz": _draw(rng, r["line_hz"], "measurement.line_hz"),
             "line_amplitude": _draw(rng, r["line_amplitude_ms2"], "measurement.line_amplitude_ms2"),
             "tones_hz": tones, "tones_amplitude": amps, "units": units,
             "bpfo_hz": characteristic_columns(spec.rig.bearings[spec.monitored_bearing], spec.operating.rpm)["bpfo_hz"]}
    for key, field in MACHINE_BACKGROUND:
        m[field] = _draw(rng, r[key], f"measurement.{key}")
    m["background_resonances"] = round(m["background_resonances"])
    order = None
    if m["other_source_modulation"] > 0:  # drawn only then: configs without the line keep their draws
        order = _draw(rng, r["other_source_order"], "measurement.other_source_order")
        m["other_source_hz"] = order * shaft_hz
    # drawn last, and only where asked: every other value is the one the run draws without it
    quiet = bool(r["quiet_share"]) and bool(rng.random() < r["quiet_share"])
    if quiet:
        m.update(dict.fromkeys(QUIET, 0.0))
    m["floor_f_hz"], m["floor_amplitude"] = r["floor"]
    try:
        meas = Measurement(**m)
    except ValueError as exc:
        raise ConfigError(f"measurement: {exc}") from None
    params = {"sensor_gain": meas.gain, "sensor_resonance_hz": meas.resonance_hz,
              "sensor_q": meas.resonance_q, "noise_rms_ms2": meas.noise_rms,
              "snr_cap_db": float("nan") if snr is None else snr, "noise_modulation": meas.noise_modulation,
              "pink_fraction": meas.pink_fraction, "line_amplitude_ms2": meas.line_amplitude,
              "gear_teeth": float(teeth), "gear_tone_ms2": tone}
    for key, field in MACHINE_BACKGROUND:
        if r[key]:  # columns only where the config uses them: older corpora keep their schema
            params[key] = float(getattr(meas, field))
    if r["other_source_modulation"]:
        params["other_source_order"] = float("nan") if order is None else order
    if r["quiet_share"]:
        params["quiet"] = float(quiet)
    return meas, params
