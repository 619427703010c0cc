"""Command-line interface: the only module that knows every command; it only wires."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from rotorfault import __version__


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return args.func(args) or 0
    except (ValueError, FileNotFoundError) as exc:  # ConfigError, SimulationDiverged and bad input
        print(f"rotorfault {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f"rotorfault {args.command}: error: {exc}", file=sys.stderr)
        return 1


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rotorfault", description=__doc__)
    p.add_argument("--version", action="version", version=f"rotorfault {__version__}")
    sub = p.add_subparsers(dest="command")

    s = sub.add_parser("simulate", help="simulate one record and write one Parquet row")
    s.add_argument("config", help="simulation config (TOML), e.g. configs/examples/outer.toml")
    s.add_argument("--out", required=True, help="output FILE.parquet")
    s.add_argument("--duration", type=float, help="record length in s (overrides measurement.duration_s)")
    s.add_argument("--seed", type=int, help="random seed (overrides seed)")
    s.add_argument("--set", action="append", default=[], metavar="dotted.key=value",
                   help="override any config value, e.g. --set operating.rpm=1500")
    s.set_defaults(func=_simulate)

    r = sub.add_parser("rigs", help="list the rig presets with their characteristic orders")
    r.set_defaults(func=_rigs)
    return p


def _simulate(args) -> int:
    from rotorfault.generator.config import parse_simulation, resolve_config
    from rotorfault.generator.simulate import parameter_columns, simulate
    from rotorfault.generator.storage import record_table, write_atomic

    out = Path(args.out)
    if out.suffix != ".parquet":
        raise ValueError(f"--out must be a .parquet file, got {out}")
    if not out.parent.is_dir():
        raise ValueError(f"--out folder does not exist: {out.parent}")
    overrides = list(args.set)
    if args.duration is not None:
        overrides.append(f"measurement.duration_s={args.duration}")
    if args.seed is not None:
        overrides.append(f"seed={args.seed}")
    resolved = resolve_config(args.config, overrides)
    spec, seed = parse_simulation(resolved)
    t0 = time.perf_counter()
    record = simulate(spec, seed)
    wall = time.perf_counter() - t0
    scalars = {**record.meta, **parameter_columns(spec)}
    write_atomic(record_table(record.channels, scalars, {"config": resolved}), out)
    n = len(next(iter(record.channels.values())))
    print(f"{out}: label={scalars['label']} {n} samples at {record.fs:g} Hz, "
          f"{len(record.channels)} channels, {wall:.1f} s wall")
    return 0


def _rigs(args) -> int:
    from rotorfault.generator.config import _Section, parse_rig, resolve_rig, rig_presets

    for name in rig_presets():
        rig = parse_rig(_Section(resolve_rig(name), "rig"))
        orders = rig.bearings[0].characteristic_orders()
        print(f"{name:12s} " + " ".join(f"{k}={v:.4f}" for k, v in orders.items())
              + f"  housing {rig.rotor.housings[0].natural_frequency_hz:.0f} Hz")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
