"""Peer check of the rotor structure against ROSS (``ross-rotordynamics``, an optional dev dependency).

For every rig preset's rotor (shaft elements, disks): the natural frequencies free-free and on
linear bearings (``--kb`` N/m at each bearing node, to ground), at rest and spinning, and the
unbalance response at the disk (or the first bearing) at speeds between the criticals, from
ROSS beside ours; the largest relative difference per rig is printed, and the run fails above
``--tolerance`` (default 1 %). The bearing contact itself is nonlinear and not ROSS's subject;
what is compared is the finite-element structure every simulation stands on.

Run (ROSS beside rotorfault): pip install ross-rotordynamics "plotly<6"; python benchmarks/peer_ross.py
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import sys

import numpy as np
from rotorfault.generator.config import rig_from, rig_presets
from rotorfault.generator.physics.assembly import RotorModel, assemble

N_MODES = 6


def _ross():
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        import ross  # optional, and noisy on import
    return ross


def ours(rotor: RotorModel, kb: float):
    """(M, K, G) of the shaft and disks alone (housings left out), and the journal DOFs, with ``kb``
    added at the bearing nodes' translations when given."""
    system = assemble(rotor)
    s = np.sort(system.shaft_node_dofs.reshape(-1))
    M, K, G = (A[np.ix_(s, s)].copy() for A in (system.M, system.K, system.G))
    index = {d: i for i, d in enumerate(s)}
    journals = [index[system.shaft_node_dofs[n, j]] for n in rotor.bearing_nodes for j in (0, 1)]
    if kb:
        K[journals, journals] += kb
    return M, K, G, {n: [index[system.shaft_node_dofs[n, j]] for j in (0, 1)] for n in range(rotor.n_nodes)}


def frequencies(M, K, G, spin):
    """Natural frequencies (Hz, ascending, rigid-body modes dropped) of M q'' + spin G q' + K q = 0."""
    n = len(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, spin * G)]])
    lam = np.linalg.eigvals(A)
    f = np.sort(lam.imag[lam.imag > 0]) / (2 * np.pi)
    return f[f > 1.0]


def ross_rotor(rs, rotor: RotorModel, kb: float):
    mats = {}
    shaft = []
    for i, e in enumerate(rotor.elements):
        m = e.material
        key = (m.youngs_modulus, m.poisson_ratio, m.density)
        if key not in mats:
            mats[key] = rs.Material(name=f"m{len(mats)}", rho=m.density, E=m.youngs_modulus, Poisson=m.poisson_ratio)
        shaft.append(rs.ShaftElement(L=e.length, idl=e.inner_diameter, odl=e.outer_diameter, material=mats[key], n=i,
                                     shear_effects=e.shear, rotary_inertia=True, gyroscopic=True))
    disks = [rs.DiskElement(n=d.node, m=d.mass, Id=d.diametral_inertia, Ip=d.polar_inertia) for d in rotor.disks]
    bearings = [rs.BearingElement(n=n, kxx=kb or 1e-6, cxx=0.0) for n in rotor.bearing_nodes]
    with contextlib.redirect_stdout(io.StringIO()):
        return rs.Rotor(shaft, disks, bearings)


def ross_frequencies(rr, spin):
    """ROSS's matrices, lateral DOFs only (ROSS 2 carries axial and torsional DOFs too, whose modes
    this lateral model has not), through the same eigensolver."""
    with contextlib.redirect_stdout(io.StringIO()):
        M, K, G = rr.M(spin), rr.K(spin), rr.G()
    nd = rr.number_dof
    lateral = [i for i in range(len(M)) if i % nd in ((0, 1, 3, 4) if nd == 6 else range(nd))]
    sel = np.ix_(lateral, lateral)
    return frequencies(np.asarray(M)[sel], np.asarray(K)[sel], np.asarray(G)[sel], spin)


def unbalance(M, K, G, dofs, node, speeds, me=1e-5):
    """|displacement| (m) at ``node`` for an unbalance ``me`` (kg m) at ``node``, undamped."""
    out = []
    ix, iy = dofs[node]
    for w in speeds:
        F = np.zeros(len(M), complex)
        F[ix], F[iy] = me * w**2, -1j * me * w**2  # a force rotating with the shaft
        x = np.linalg.solve(K - w**2 * M + 1j * w * w * G, F)
        out.append(abs(x[ix]))
    return np.array(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--kb", type=float, default=1e8, help="linear bearing stiffness (N/m)")
    ap.add_argument("--tolerance", type=float, default=0.01)
    args = ap.parse_args(argv)
    rs = _ross()
    worst_all = 0.0
    for name in rig_presets():
        rotor = rig_from(name).rotor
        rows = []
        for kb, what in ((0.0, "free-free"), (args.kb, f"on {args.kb:.0e} N/m bearings")):
            M, K, G, dofs = ours(rotor, kb)
            rr = ross_rotor(rs, rotor, kb)
            for rpm in (0.0, 3000.0):
                spin = rpm * math.pi / 30
                a = frequencies(M, K, G, spin)[:N_MODES]
                b = ross_frequencies(rr, spin)[:N_MODES]
                n = min(len(a), len(b))
                rows.append((f"{what}, {rpm:.0f} rpm", a[:n], b[:n], np.max(np.abs(a[:n] / b[:n] - 1))))
        M, K, G, dofs = ours(rotor, args.kb)
        node = rotor.disks[0].node if rotor.disks else rotor.bearing_nodes[0]
        f1 = frequencies(M, K, G, 0.0)[0]
        speeds = 2 * math.pi * f1 * np.array([0.3, 0.6, 1.4])  # away from the first critical
        rr = ross_rotor(rs, rotor, args.kb)
        with contextlib.redirect_stdout(io.StringIO()):
            resp = rr.run_unbalance_response(node, 1e-5, 0.0, frequency=speeds)
        theirs = np.abs(np.asarray(resp.forced_resp)[rr.number_dof * node, :])
        mine = unbalance(M, K, G, dofs, node, speeds)
        rows.append((f"unbalance response at node {node}, {', '.join(f'{w * 30 / math.pi:.0f}' for w in speeds)} rpm",
                     mine, theirs, np.max(np.abs(mine / theirs - 1))))
        worst = max(r[3] for r in rows)
        worst_all = max(worst_all, worst)
        print(f"{name}: {len(rotor.elements)} elements, {len(rotor.disks)} disks; largest difference {worst:.3%}")
        for what, a, b, d in rows:
            print(f"  {what}: ours {np.array2string(a, precision=4)} ROSS {np.array2string(b, precision=4)} "
                  f"({d:.3%})")
    print(f"max_relative_difference={worst_all:.4%}")
    return 0 if worst_all <= args.tolerance else 1


if __name__ == "__main__":
    sys.exit(main())
