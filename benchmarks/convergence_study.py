"""Convergence study that sets the internal step (docs/MODEL.md).

For healthy, outer, inner and ball cases on each rig (``--rigs``, default the two-bearing
cwru_6205 and the paper rig) at 25.6 kHz output, simulates 0.3 s (after 0.1 s transient) at
internal rates 25.6 kHz x {2, 4, 5, 6, 8, 16} and compares the decimated housing
acceleration with x 32: relative error of RMS, of peak, and the waveform RMS difference.
Prints one table, then the rule's verdict: the smallest multiple at which RMS and peak are
within 1 % in every case, against the shipped default (``SolverSettings.min_internal_rate``).

Run: python benchmarks/convergence_study.py [--rigs cwru_6205,paper]
"""

from __future__ import annotations

import argparse
import os

import numpy as np
from rotorfault.generator.config import parse_simulation, resolve_config
from rotorfault.generator.simulate import simulate
from rotorfault.generator.spec import SolverSettings

HERE = os.path.dirname(os.path.abspath(__file__))


MULTIPLES = (2, 4, 5, 6, 8, 16)
SENSITIVE = 0.05  # x32 and x64 waveforms further apart than this: the trajectory itself diverges


def _runs(rig, case, duration, transient, multiples):
    path = os.path.join(HERE, "..", "configs", "examples", f"{case}.toml")
    out = {}
    for k in multiples:
        spec, seed = parse_simulation(resolve_config(path, [
            f"rig='{rig}'", f"measurement.duration_s={duration}", f"measurement.transient_s={transient}",
            f"solver.internal_rate_hz={25600 * k}"]))
        out[k] = simulate(spec, seed).channels["b1_housing_y"]
    return out


def _errors(x, ref):
    return (abs(x.std() / ref.std() - 1), abs(np.abs(x).max() / np.abs(ref).max() - 1),
            float(np.sqrt(np.mean((x - ref) ** 2)) / ref.std()))


def _rule(worst) -> int | None:
    return next((k for k in MULTIPLES if all(worst[j] < 0.01 for j in MULTIPLES if j >= k)), None)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rigs", default="cwru_6205,paper")
    rigs = ap.parse_args().rigs.split(",")
    shipped = SolverSettings().min_internal_rate / 25600
    print("Long horizon: 0.3 s after a 0.1 s transient, against x32; 'sensitive' where x32 and x64 differ "
          f"by more than {SENSITIVE:.0%} in waveform (the trajectory diverges at any step).\n")
    print("| rig | case | x | RMS err | peak err | waveform err |")
    print("|---|---|---|---|---|---|")
    worst = dict.fromkeys(MULTIPLES, 0.0)
    short_worst = dict.fromkeys(MULTIPLES, 0.0)
    sensitive, short_rows = [], []
    for rig in rigs:
        for case in ("healthy", "outer", "inner", "ball"):
            runs = _runs(rig, case, 0.3, 0.1, (*MULTIPLES, 32, 64))
            drift = _errors(runs[32], runs[64])[2]
            if drift > SENSITIVE:
                sensitive.append(f"{rig}/{case} (x32 vs x64: {drift:.0%})")
            for k in MULTIPLES:
                rms, peak, wave = _errors(runs[k], runs[32])
                if drift <= SENSITIVE:
                    worst[k] = max(worst[k], rms, peak)
                flag = " (sensitive)" if drift > SENSITIVE else ""
                print(f"| {rig} | {case}{flag} | {k} | {rms:.2%} | {peak:.2%} | {wave:.2%} |", flush=True)
            short = _runs(rig, case, 0.01, 0.0, (*MULTIPLES, 64))
            for k in MULTIPLES:
                rms, peak, wave = _errors(short[k], short[64])
                short_worst[k] = max(short_worst[k], rms, peak)
                short_rows.append(f"| {rig} | {case} | {k} | {rms:.2%} | {peak:.2%} | {wave:.2%} |")
    print("\nShort horizon: the first 10 ms from static equilibrium, against x64 (every case).\n")
    print("| rig | case | x | RMS err | peak err | waveform err |")
    print("|---|---|---|---|---|---|")
    print("\n".join(short_rows))
    print("\nsensitive cases (left out of the long-horizon rule): " + (", ".join(sensitive) or "none"))
    for name, w in (("long horizon, insensitive cases", worst), ("short horizon, every case", short_worst)):
        chosen = _rule(w)
        print(f"{name}: worst RMS/peak error per multiple " + ", ".join(f"x{k} {v:.2%}" for k, v in w.items()))
        print(f"  rule (RMS and peak within 1 %): x{chosen}; shipped default x{shipped:g} "
              f"({'holds' if chosen is not None and shipped >= chosen else 'DOES NOT HOLD'})")


if __name__ == "__main__":
    main()
