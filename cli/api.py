"""The Python API: every workflow of the command line as one function (the CLI only wraps these).

>>> import rotorfault as rf
>>> rf.bundled_configs()[:3]
['cwru_6205_12k', 'cwru_6205_48k', 'femto_25k6']
>>> rf.config_path("quickstart").name
'quickstart.toml'

A corpus, a model and a report from a notebook (no ``__main__`` guard needed)::

    summary = rf.generate("rig_25k6", "corpus", rig="cwru_6205", rpm="600:1800", windows=2000)
    ds = rf.load_corpus("corpus", labels="location")            # a torch Dataset
    rf.train("corpus", "run", epochs=15)
    report = rf.evaluate("run", "real_corpus", out="report.json")

Errors are Python errors naming the parameter (``windows``, ``rpm``...), never a CLI flag;
nothing here switches a matplotlib backend or seeds a global random generator.
"""

from __future__ import annotations

import copy
import dataclasses
import importlib.resources as ir
import tempfile
from pathlib import Path
from typing import Any

from rotorfault.generator.limits import is_number, is_whole


def bundled_configs() -> list[str]:
    """Names of the corpus configs shipped with rotorfault (usable wherever a config path is)."""
    root = ir.files("rotorfault.configs")
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def config_path(config: str | Path) -> Path:
    """A config file: an existing path, or the name of a bundled config (``rig_25k6``,
    ``rig_25k6.toml``, ``examples/outer``)."""
    from rotorfault.configs import bundled

    p = Path(config)
    if p.is_file():
        return p
    if (shipped := bundled(str(config))) is not None:
        return shipped
    raise FileNotFoundError(f"config file not found: {config} (nor a bundled config of that name; bundled: "
                            f"{', '.join(bundled_configs())})")


def load_config(config: str | Path | dict) -> tuple[dict, Path | None]:
    """``(config dict, folder its relative paths are read from)`` for a path, a bundled name or a dict."""
    from rotorfault.generator.config import load_toml

    if isinstance(config, dict):
        return copy.deepcopy(config), None
    path = config_path(config)
    return load_toml(path), path.parent


def calibrate(healthy: str | Path):
    """Estimates of a machine's background from its healthy recordings: an imported corpus
    folder, or a rig manifest ``.toml`` (imported to a temporary folder first)."""
    from rotorfault.datasets.calibration import estimate
    from rotorfault.datasets.importers import import_rig

    path = Path(healthy)
    if path.is_file() and path.suffix == ".toml":
        with tempfile.TemporaryDirectory(prefix="rotorfault-calibrate-") as tmp:
            # the healthy recordings only: the faults of a mixed manifest are neither read nor imported
            import_rig(path, Path(tmp) / "healthy", window=1024, only_labels=("normal",))
            # the manifest is the source a corpus records, not the temporary folder (gone after this)
            return dataclasses.replace(estimate(Path(tmp) / "healthy"), source=str(path.resolve()))
    if path.is_dir():
        return estimate(path)
    raise ValueError(f"calibrate: {healthy} is neither a corpus folder nor a rig manifest (.toml)")


def plan(config: str | Path | dict, *, calibrate: Any = None, **overrides):
    """The validated plan of a corpus (every run drawn, nothing simulated): ``config`` (path,
    bundled name or dict) with ``overrides`` (rig, rpm and load_n as 'MIN:MAX', a number or
    (min, max), fs, classes as a list or 'a,b', windows, window_length, window_revolutions, seed) and an optional calibration (a ``Calibration``
    or the healthy recordings to estimate it from)."""
    from rotorfault.generator.sampling import apply_cli_overrides, plan_corpus

    cfg, base = load_config(config)
    cfg = apply_cli_overrides(cfg, **_python_overrides(overrides))
    if calibrate is not None:  # the data layer (and torch with it) only where a calibration is asked for
        from rotorfault.datasets.calibration import Calibration, apply

        cal = calibrate if isinstance(calibrate, Calibration) else globals()["calibrate"](calibrate)
        cfg = apply(cfg, cal)
    return plan_corpus(cfg, base)


OVERRIDES = ("rig", "bearing", "rpm", "load_n", "fs", "classes", "windows", "window_length", "window_revolutions", "seed")


def _python_overrides(overrides: dict) -> dict:
    """``plan``'s overrides in the command line's forms: ranges may also be given as (min, max) and
    classes as a list; a name that is not an override is refused, naming those that are."""
    unknown = sorted(set(overrides) - set(OVERRIDES))
    if unknown:
        raise TypeError(f"unknown override {', '.join(map(repr, unknown))} (accepted: {', '.join(OVERRIDES)})")
    out = dict(overrides)
    if isinstance(out.get("bearing"), str):
        from rotorfault.generator.config import bearing_option

        out["bearing"] = bearing_option(out["bearing"])
    for key in ("rpm", "load_n"):
        v = out.get(key)
        if isinstance(v, (list, tuple)):
            if len(v) != 2:
                raise ValueError(f"{key} takes 'MIN:MAX', one number or (min, max), got {v!r}")
            out[key] = f"{v[0]}:{v[1]}"
    if isinstance(out.get("classes"), (list, tuple)):
        out["classes"] = ",".join(map(str, out["classes"]))
    elif out.get("classes") is not None and not isinstance(out["classes"], str):
        raise ValueError(f"classes takes a list of labels or 'a,b,c', got {out['classes']!r}")
    return out


def generate(config: str | Path | dict, out: str | Path, *, workers: int | None = None, resume: bool = False,
             overwrite: bool = False, backend: str = "local", scheduler: str | None = None,
             progress: bool = False, calibrate: Any = None, pool: Any = None, **overrides):
    """Generate a labelled corpus into ``out`` (a folder or an fsspec URL); returns its
    ``Summary``. See ``plan`` for ``config``, ``calibrate`` and ``overrides``; ``config`` may also
    be a plan that ``plan`` returned (then it is generated as it is). ``pool``: a
    ``WorkerPool(workers)`` (``rotorfault.generator.processes``) started before planning, whose
    processes then start while the plan is built (the command line does this)."""
    from rotorfault.generator.corpus import generate as _generate
    from rotorfault.generator.sampling import CorpusPlan

    if isinstance(config, CorpusPlan):
        if calibrate is not None or overrides:
            raise ValueError("generate: a plan is generated as it is; give calibrate and overrides to plan()")
        the_plan = config
    else:
        the_plan = plan(config, calibrate=calibrate, **overrides)
    return _generate(the_plan, out, workers=workers, resume=resume, overwrite=overwrite, backend=backend,
                     scheduler=scheduler, progress=progress, pool=pool)


def simulate(config: str | Path | dict, *, seed: int | None = None, duration_s: float | None = None,
             set: list[str] | tuple[str, ...] = (), out: str | Path | None = None):
    """Simulate one record (a simulation config: path, bundled name such as ``examples/outer``,
    or dict) and return it; with ``out`` (``.parquet``), also write it (replacing only a record
    of ours). ``set``: ``key=value`` overrides as on the command line."""
    from rotorfault.generator.config import ConfigError, parse_simulation, resolve_config
    from rotorfault.generator.output import OutputError, file_is_ours
    from rotorfault.generator.sampling import check_simulation_memory
    from rotorfault.generator.simulate import simulate as _simulate
    from rotorfault.generator.spec import parameter_columns
    from rotorfault.generator.storage import record_table, refuse_inside_corpus, write_atomic

    overrides = [set] if isinstance(set, str) else list(set)  # one override given as a bare string
    if duration_s is not None and not is_number(duration_s):
        raise ConfigError(f"duration_s must be a number of seconds, got {duration_s!r}")
    if seed is not None and not is_whole(seed):
        raise ConfigError(f"seed must be a whole number, got {seed!r}")
    if duration_s is not None:
        overrides.append(f"measurement.duration_s={duration_s}")
    if seed is not None:
        overrides.append(f"seed={seed}")
    if isinstance(config, dict):  # the steps of resolve_config, on a dict (rig paths from the working folder)
        from rotorfault.generator.config import (
            apply_overrides,
            reject_non_finite,
            resolve_rig,
        )

        data = reject_non_finite(copy.deepcopy(config))
        whole_rig = [o for o in overrides if o.split("=", 1)[0].strip() == "rig"]
        data = apply_overrides(data, whole_rig)
        if "rig" not in data:
            raise ConfigError("missing key 'rig' (a preset name, a rig TOML path or a table)")
        data["rig"] = resolve_rig(data["rig"], None)
        resolved = apply_overrides(data, [o for o in overrides if o not in whole_rig])
    else:
        resolved = resolve_config(config_path(config), overrides)
    spec, seed_ = parse_simulation(resolved)
    check_simulation_memory(spec)  # refused with the estimate, not a MemoryError traceback minutes in
    if out is not None:
        out = Path(out)
        if out.suffix != ".parquet":
            raise OutputError(f"out must be a .parquet file, got {out}")
        if not out.parent.is_dir():
            raise OutputError(f"output folder does not exist: {out.parent}")
        refuse_inside_corpus(out, "the record")
        if not file_is_ours(out, is_record):
            raise OutputError(f"{out} exists and is not a rotorfault record; refusing to replace it")
    record = _simulate(spec, seed_)
    if out is not None:
        write_atomic(record_table(record.channels, {**record.meta, **parameter_columns(spec)},
                                  {"config": resolved}), out)
    return record


def is_record(path: Path) -> bool:
    """A Parquet file written by ``simulate`` (our schema marker in its metadata)."""
    import pyarrow.parquet as pq

    meta = pq.read_schema(path).metadata or {}
    # a corpus shard carries the schema marker too, but not the config a record is written with
    return b"rotorfault.schema_version" in meta and b"rotorfault.config" in meta


def load_corpus(path: str | Path, **kwargs):
    """A corpus folder (synthetic or imported real) as a PyTorch ``Dataset``
    (``rotorfault.datasets.corpus.CorpusDataset``; keyword arguments as there)."""
    from rotorfault.datasets.corpus import CorpusDataset

    return CorpusDataset(path, **kwargs)


def import_rig(manifest: str | Path, out: str | Path, **kwargs) -> dict:
    """Real recordings described by a rig manifest, written as a corpus (see
    ``rotorfault.datasets.importers.import_rig``); returns its manifest."""
    from rotorfault.datasets.importers import import_rig as _import_rig

    return _import_rig(manifest, out, **kwargs)


def train(corpus: str | Path, out: str | Path, **kwargs) -> dict:
    """Train a diagnoser on a synthetic corpus (``rotorfault.models.train.train``); ``log=None``
    keeps it quiet. Returns the run's config."""
    from rotorfault.models.train import train as _train

    return _train(corpus, out, **kwargs)


def evaluate(run: str | Path, data: str | Path, out: str | Path | None = None, **kwargs) -> dict:
    """Score a trained run on any corpus (``rotorfault.models.evaluate.evaluate``)."""
    from rotorfault.models.evaluate import evaluate as _evaluate

    return _evaluate(run, data, out, **kwargs)


def signatures(data: str | Path, labels: str = "location", threshold: float = 3.0, channel: str | None = None,
               progress: bool = False, per_window: bool = False, revolutions: float | None = None) -> dict:
    """The envelope reading of every recording of ``data`` (``rotorfault.models.signatures.audit``);
    with ``per_window``, of every window by itself (``window_audit``; windows re-cut to
    ``revolutions`` shaft revolutions where given)."""
    from rotorfault.models.signatures import audit, window_audit

    if per_window:
        return window_audit(data, labels=labels, threshold=threshold, channel=channel, revolutions=revolutions,
                            progress=progress)
    if revolutions is not None:
        raise ValueError("revolutions applies only with per_window=True")
    return audit(data, labels=labels, threshold=threshold, channel=channel, progress=progress)


def export_hub(corpus: str | Path, dest: str | Path, copy_files: bool = False) -> Path:
    """A checked corpus laid out for the Hugging Face Hub in the new folder ``dest``: the dataset
    card as ``README.md``, the shards under ``data/`` (``rotorfault.generator.export``); ``dest``
    is still a rotorfault corpus."""
    from rotorfault.generator.export import export_hub as _export_hub

    return _export_hub(corpus, dest, copy_files)


__all__ = ["bundled_configs", "calibrate", "config_path", "evaluate", "export_hub", "generate", "import_rig",
           "load_config", "load_corpus", "plan", "signatures", "simulate", "train"]
