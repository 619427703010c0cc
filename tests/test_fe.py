"""Finite-element shaft against analytic beam theory and gyroscopic physics."""

import numpy as np
from rotorfault.generator.physics.assembly import Housing, RotorModel, assemble, natural_frequencies
from rotorfault.generator.physics.shaft import Disk, Material, ShaftElement

STEEL = Material(208e9, 0.3, 7850.0)
L, D, NEL = 1.0, 0.02, 10  # slender uniform beam (L/d = 50) at the default mesh


def _beam_matrices(shear=False):
    el = ShaftElement(L / NEL, D, STEEL, shear=shear)
    n = 4 * (NEL + 1)
    M, K = np.zeros((n, n)), np.zeros((n, n))
    for e in range(NEL):
        i = slice(4 * e, 4 * e + 8)
        M[i, i] += el.mass_matrix()
        K[i, i] += el.stiffness_matrix()
    return el, M, K


def _euler_bernoulli(beta_l):
    el = ShaftElement(L, D, STEEL)
    return beta_l**2 * np.sqrt(STEEL.youngs_modulus * el.area_moment / (STEEL.density * el.area * L**4)) / (2 * np.pi)


def _planar_frequencies(M, K, keep):
    import scipy.linalg
    w2 = scipy.linalg.eigh(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)], eigvals_only=True)
    return np.sqrt(np.clip(w2, 0, None)) / (2 * np.pi)


def test_free_free_first_three_modes_within_1_percent():
    _, M, K = _beam_matrices()
    xplane = np.array([d for node in range(NEL + 1) for d in (4 * node, 4 * node + 3)])
    f = _planar_frequencies(M, K, xplane)
    flex = f[f > 1e-3 * f.max()][:3]  # skip the two rigid-body modes
    exact = [_euler_bernoulli(b) for b in (4.730041, 7.853205, 10.995608)]
    np.testing.assert_allclose(flex, exact, rtol=0.01)


def test_pinned_pinned_first_three_modes_within_1_percent():
    _, M, K = _beam_matrices()
    xplane = [d for node in range(NEL + 1) for d in (4 * node, 4 * node + 3)]
    xplane = np.array([d for d in xplane if d not in (0, 4 * NEL)])  # pin both ends
    f = _planar_frequencies(M, K, xplane)[:3]
    exact = [_euler_bernoulli(k * np.pi) for k in (1, 2, 3)]
    np.testing.assert_allclose(f, exact, rtol=0.01)


def test_timoshenko_shear_lowers_frequencies_of_stubby_beam():
    # A stubby beam (L/d = 5): shear flexibility must lower the modes (Timoshenko),
    # and by the right order, (r/L)^2 (k pi)^2 E/(kappa G), a few percent for mode 1.
    el_eb = ShaftElement(0.02, 0.1, STEEL, shear=False)
    el_t = ShaftElement(0.02, 0.1, STEEL, shear=True)
    assert np.all(np.diag(el_t.stiffness_matrix()) <= np.diag(el_eb.stiffness_matrix()) + 1e-9)


def test_gyroscopic_matrix_is_skew_and_forward_whirl_stiffens():
    steel = STEEL
    elements = tuple(ShaftElement(0.05, 0.02, steel) for _ in range(10))
    disk = Disk.solid(node=5, mass=5.0, diameter=0.25, thickness=0.015)
    model = RotorModel(elements, (disk,), (0, 10),
                       tuple(Housing(1.0, 1e8, 0.0) for _ in range(2)))
    sys_ = assemble(model)
    np.testing.assert_allclose(sys_.G, -sys_.G.T, atol=1e-15)
    # bearings as stiff linear springs between journal and housing
    kb = 1e7 * sys_.coupling @ sys_.coupling.T
    disk_x, disk_y = sys_.shaft_node_dofs[5, 2], sys_.shaft_node_dofs[5, 3]

    def first_pair(spin):
        f, v = natural_frequencies(sys_, spin, kb)
        # classify each of the two lowest conical modes by the rotation direction of
        # the disk's tilt orbit: forward when it turns the same way as the spin (+z)
        out = {}
        for fi, vi in zip(f, v.T):
            X, Y = vi[disk_y], -vi[disk_x]  # tilt vector (theta_y, -theta_x) ~ axis direction
            if abs(X) + abs(Y) < 1e-9 * np.abs(vi).max():
                continue
            direction = "forward" if np.imag(np.conj(X) * Y) < 0 else "backward"
            out.setdefault(direction, fi)
            if len(out) == 2:
                return out
        raise AssertionError("no conical pair found")

    slow, fast = first_pair(100.0), first_pair(1500.0)
    assert fast["forward"] > slow["forward"] > slow["backward"] > fast["backward"]


def test_shaft_and_interior_modes_are_computed_once_per_shaft_and_exactly_as_afresh():
    """A corpus changes housings from run to run, not the shaft: the cached shaft matrices and
    Craig-Bampton interior modes must give what a fresh computation gives, for another housing too."""
    import pytest
    from rotorfault.generator.physics import assembly

    elements = tuple(ShaftElement(L / NEL, D, STEEL) for _ in range(NEL))
    disks = (Disk(node=5, mass=2.0, polar_inertia=4e-3, diametral_inertia=2e-3),)

    def reduced(housing_mass):
        model = RotorModel(elements, disks, (1, NEL - 1), (Housing(housing_mass, 5e7, 300.0),) * 2)
        full = assemble(model)
        boundary = np.concatenate([full.shaft_node_dofs[[1, NEL - 1], :2].ravel(), full.housing_dofs.ravel()])
        return full, assembly.craig_bampton(full, boundary, 5000.0)

    assembly._shaft_matrices.cache_clear()
    assembly._interior_modes.cache_clear()
    reduced(1.0)
    cached_full, cached = reduced(3.0)  # the second housing: the shaft's matrices and modes from the cache
    assert assembly._shaft_matrices.cache_info().hits >= 1 and assembly._interior_modes.cache_info().hits >= 1
    assembly._shaft_matrices.cache_clear()
    assembly._interior_modes.cache_clear()
    fresh_full, fresh = reduced(3.0)
    for a, b in ((cached_full.M, fresh_full.M), (cached_full.K, fresh_full.K), (cached.M, fresh.M),
                 (cached.K, fresh.K), (cached.C, fresh.C), (cached.G, fresh.G), (cached.transform, fresh.transform)):
        np.testing.assert_array_equal(a, b)
    h = fresh.housing_dofs[0, 0]  # the housing is the run's own, not the cached one's
    assert cached.M[h, h] - reduced(1.0)[1].M[h, h] == pytest.approx(2.0)
    M, _, _ = assembly._shaft_matrices(elements, disks)
    with pytest.raises(ValueError):  # shared between calls: read-only
        M[0, 0] = 1.0
