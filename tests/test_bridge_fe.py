"""FE assembly of the bridge against closed forms, conservation of mass and a second model."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from helpers import rel_err
from vbi_jax.bridge import (
    AbutmentBearings,
    BridgeSpec,
    PierSpec,
    assemble_bridge,
    frame_mass,
    modal_reduction,
)

E = 34.5e9
G = E / 2.4
SPEC = BridgeSpec()
MU = SPEC.deck_mass_per_length
IM = SPEC.deck_torsional_mass
A, J, IV, IH = 13.2, 48.81, 29.87, 205.66


def beam(L, bearings=AbutmentBearings(), max_el=1.5, stiffness="uncracked", extra=()):
    """A straight single-span deck without piers."""
    return assemble_bridge(
        BridgeSpec(
            spans=(L,), piers=(), radius=math.inf, bearings=bearings, max_deck_element=max_el, stiffness=stiffness
        ),
        extra_restraints=extra,
    )


def freqs_by_direction(model, n=40):
    modal = modal_reduction(model, n)
    f = np.asarray(modal.frequencies)
    d = np.argmax(np.asarray(modal.direction_fractions), axis=1)
    return {k: f[d == k] for k in range(4)}  # 0 t, 1 n, 2 z, 3 torsion


def test_element_mass_rigid_translation():
    # consistent mass moves a rigid translation with the whole element mass (all three directions)
    m = frame_mass(100.0, 7.0, 2.5)[0]
    for i in range(3):
        r = np.zeros(12)
        r[i] = r[6 + i] = 1.0
        assert r @ m @ r == pytest.approx(250.0, rel=1e-14)


def test_simply_supported_vertical_and_horizontal():
    L = 30.0
    by = freqs_by_direction(beam(L, AbutmentBearings(tangential=True)))
    for k, I in ((2, IV), (1, IH)):
        for n in (1, 2, 3):
            exact = n**2 * math.pi / (2 * L**2) * math.sqrt(E * I / MU)
            assert rel_err(by[k][n - 1], exact) < 5e-3
            assert rel_err(by[k][n - 1], exact) < 1e-4  # 20 cubic elements: far better than 0.5 %


def test_axial_bar_fixed_fixed_and_torsion():
    L, h = 30.0, 1.5
    by = freqs_by_direction(beam(L, AbutmentBearings(tangential=True), max_el=h))
    for n in (1, 2):
        kh = n * math.pi / L * h
        # discrete dispersion of linear consistent-mass elements: exact for the FE model
        disc = math.sqrt(6 * (1 - math.cos(kh)) / (2 + math.cos(kh))) / h / (2 * math.pi)
        for k, c in ((0, math.sqrt(E * A / MU)), (3, math.sqrt(G * J / IM))):
            assert rel_err(by[k][n - 1], n / (2 * L) * c) < 5e-3  # continuum
            assert rel_err(by[k][n - 1], disc * c) < 1e-8


def test_two_span_continuous():
    # spans 30 + 30: an intermediate bearing at s = 30 (vertical and radial)
    L = 30.0
    m = beam(2 * L, AbutmentBearings(tangential=True), extra=[(L, 1), (L, 2)])
    mid = int(np.argmin(np.abs(m.deck_s - L)))
    assert m.deck_s[mid] == pytest.approx(L)
    # the same through with_restraints on the model
    m0 = beam(2 * L, AbutmentBearings(tangential=True))
    m1 = m0.with_restraints([(m0.deck_nodes[mid], 1), (m0.deck_nodes[mid], 2)])
    np.testing.assert_allclose(m1.eigen(4)[0], m.eigen(4)[0], rtol=1e-10)
    by = freqs_by_direction(m)
    for k, I in ((2, IV), (1, IH)):
        c = math.sqrt(E * I / MU) / (2 * math.pi)
        assert rel_err(by[k][0], (math.pi / L) ** 2 * c) < 1e-4  # = the simple span
        assert rel_err(by[k][1], (3.9266 / L) ** 2 * c) < 1e-4  # clamped-pinned span


def test_cantilever_bending_torsion_axial():
    L = 20.0
    free = AbutmentBearings(radial=False, vertical=False, torsion=False)
    m = beam(L, free, max_el=1.0, extra=[(0.0, j) for j in range(6)])
    by = freqs_by_direction(m)
    for k, I in ((2, IV), (1, IH)):
        c = math.sqrt(E * I / MU) / (2 * math.pi)
        for n, beta in enumerate((1.875104, 4.694091, 7.854757)):
            assert rel_err(by[k][n], (beta / L) ** 2 * c) < 5e-4
    for n in (1, 2):
        kh = (2 * n - 1) * math.pi / (2 * L) * 1.0
        disc = math.sqrt(6 * (1 - math.cos(kh)) / (2 + math.cos(kh))) / 1.0 / (2 * math.pi)
        for k, c in ((3, math.sqrt(G * J / IM)), (0, math.sqrt(E * A / MU))):
            assert rel_err(by[k][n - 1], (2 * n - 1) / (4 * L) * c) < 5e-3  # continuum
            assert rel_err(by[k][n - 1], disc * c) < 1e-8  # the linear elements' own dispersion


def _pier_model(stiffness="uncracked"):
    # a uniform pier under a very short free deck: the pier top sees the load alone
    pier = PierSpec(height=20.0, tangential_base=4.0)
    spec = BridgeSpec(
        spans=(0.5, 0.5),
        piers=(pier,),
        radius=math.inf,
        stiffness=stiffness,
        bearings=AbutmentBearings(radial=False, vertical=False, torsion=False),
    )
    return assemble_bridge(spec), pier


@pytest.mark.parametrize("stiffness", ["uncracked", "effective"])
def test_pier_top_flexibility(stiffness):
    m, pier = _pier_model(stiffness)
    top = m.pier_nodes[0][-1]
    sec = pier.section_at(0.0)
    H = pier.height
    f = 0.5 if stiffness == "effective" else 1.0
    expected = {
        0: H**3 / (3 * E * f * sec.inertia_tangential),  # force along the tangent
        1: H**3 / (3 * E * f * sec.inertia_radial),  # radial
        2: H / (E * sec.area),  # vertical (axial)
        5: H / (G * sec.torsion_constant),
    }  # torque about the vertical
    for dof, flex in expected.items():
        load = np.zeros(m.n_dofs)
        load[m.dof_index(top, dof)] = 1.0
        u = np.linalg.solve(m.K, load)
        assert rel_err(u[m.dof_index(top, dof)], flex) < 1e-9


def test_total_mass_equals_analytic():
    m = assemble_bridge(SPEC)
    deck = MU * SPEC.length
    piers = 0.0
    lost_z = 0.0
    for p in SPEC.piers:
        b_mean = 0.5 * (p.tangential_top + p.tangential_base)
        area_mean = b_mean * 6.0 - (b_mean - 1.0) * 5.0
        piers += 2600.0 * p.height * area_mean  # the area is linear in b: exact
        le = p.height / SPEC.pier_elements
        a1 = p.section_at(0.5 * le).area
        lost_z += 2.0 / 3.0 * 2600.0 * a1 * le  # axial mass lumped at the fixed base node
    total = deck + piers
    full = m.total_mass(include_restrained=True)
    # chords are shorter than the arc by L (h/R)^2 / 24: 2 kg here
    np.testing.assert_allclose(full, total, rtol=1e-6)
    h = np.diff(m.deck_s)
    chords = np.sum(2 * SPEC.radius * np.sin(h / (2 * SPEC.radius)))
    total = MU * chords + piers
    np.testing.assert_allclose(full, total, rtol=1e-11)
    h0 = m.deck_s[1] - m.deck_s[0]
    h1 = m.deck_s[-1] - m.deck_s[-2]
    lost_z += 264.0 / 420.0 * MU * (h0 + h1)  # vertical Hermitian mass at the two bearings
    assert rel_err(m.total_mass()[2], total - lost_z) < 1e-6


def test_matrices_symmetric_positive_definite():
    m = assemble_bridge(SPEC)
    for A_ in (m.K, m.M, m.C):
        assert np.abs(A_ - A_.T).max() <= 1e-12 * np.abs(A_).max()
    assert scipy.linalg.eigvalsh(m.M).min() > 0
    w, _ = m.eigen(1)
    assert w[0] > 2 * math.pi * 0.5  # smallest eigenvalue clearly positive (first mode ~1.3 Hz)
    assert np.linalg.cholesky(m.K).shape == m.K.shape


def test_influence_vectors_are_rigid_translations():
    # K r = 0 on the full, unrestrained structure: a rigid translation stores no strain energy
    m = assemble_bridge(SPEC)
    dofs = m.full_dofs
    r = np.zeros((dofs.shape[0], 3))
    tr = dofs[:, 1] < 3
    r[tr] = m.node_frames[dofs[tr, 0], dofs[tr, 1], :]
    assert np.abs(m.full_K @ r).max() < 1e-6 * np.abs(m.full_K).max()
    np.testing.assert_allclose(r[m.free], m.influence, atol=0)


def test_rayleigh_damping_five_percent_in_modes_1_2():
    m = assemble_bridge(SPEC)
    w, phi = m.eigen(3)
    zeta = np.diag(phi.T @ m.C @ phi) / (2 * w)
    np.testing.assert_allclose(zeta[:2], 0.05, rtol=1e-6)
    assert zeta[2] != pytest.approx(0.05, rel=1e-3)


def test_large_radius_recovers_straight_deck():
    T_straight = 2 * np.pi / assemble_bridge(SPEC.replace(radius=math.inf)).eigen(10)[0]
    T_large = 2 * np.pi / assemble_bridge(SPEC.replace(radius=1e7)).eigen(10)[0]
    T_curved = 2 * np.pi / assemble_bridge(SPEC).eigen(10)[0]
    np.testing.assert_allclose(T_large, T_straight, rtol=1e-5)
    assert np.abs(T_curved / T_straight - 1).max() > 1e-3  # curvature matters at R = 750 m


def test_mesh_convergence_reference_bridge():
    T = [2 * np.pi / assemble_bridge(SPEC.replace(max_deck_element=h)).eigen(10)[0] for h in (3.0, 1.5, 0.75)]
    d1 = np.abs(T[1] / T[0] - 1)
    d2 = np.abs(T[2] / T[1] - 1)
    assert d2.max() < 5e-3
    assert np.all(d2 <= d1 + 1e-12)
    assert d2.max() < 0.5 * d1.max()


def test_effective_longer_than_uncracked():
    Tu = 2 * np.pi / assemble_bridge(SPEC.replace(stiffness="uncracked")).eigen(10)[0]
    Te = 2 * np.pi / assemble_bridge(SPEC.replace(stiffness="effective")).eigen(10)[0]
    assert np.all(Te > Tu)
    assert Te[0] / Tu[0] > 1.1  # the first (radial) mode leans on the piers


def test_line_mass_rigid_link():
    m = assemble_bridge(SPEC.replace(radius=math.inf))
    mu, lat, hgt = 0.3 * 4000.0, -2.5, 2.0
    m2 = m.with_line_mass(mu, lat, hgt)
    added = m2.total_mass(include_restrained=True) - m.total_mass(include_restrained=True)
    np.testing.assert_allclose(added, mu * m.length, rtol=1e-12)
    # rigid rotation about the straight deck axis: rotary inertia mu (e_y^2 + e_z^2) per metre
    rot = np.zeros(m.full_dofs.shape[0])
    deck_rows = np.isin(m.full_dofs[:, 0], m.deck_nodes) & (m.full_dofs[:, 1] == 3)
    rot[deck_rows] = 1.0
    d_rot = rot @ (m2.full_M - m.full_M) @ rot
    assert rel_err(d_rot, mu * m.length * (lat**2 + hgt**2)) < 1e-12
    w1, w2 = m.eigen(10)[0], m2.eigen(10)[0]
    assert np.all(w2 < w1)
    # damping refitted to 5 % in modes 1, 2 of the heavier model
    _, phi = m2.eigen(2)
    np.testing.assert_allclose(np.diag(phi.T @ m2.C @ phi) / (2 * w2[:2]), 0.05, rtol=1e-6)


def test_reference_build_is_fast():
    import time

    t0 = time.perf_counter()
    m = assemble_bridge(SPEC)
    assert time.perf_counter() - t0 < 3.0
    assert m.deck_s.size == 139 and len(m.pier_nodes) == 4
    assert all(p.size == SPEC.pier_elements + 1 for p in m.pier_nodes)


def test_mechanism_and_bad_requests_raise():
    from vbi_jax import VbiInputError

    # a single span whose bearings leave it free to slide along its axis
    with pytest.raises(VbiInputError, match="mechanism") as e:
        assemble_bridge(BridgeSpec(spans=(20.0,), piers=(), radius=math.inf))
    assert e.value.field == "K"
    m = beam(10.0, AbutmentBearings(tangential=True), max_el=2.5)
    with pytest.raises(VbiInputError) as e:
        modal_reduction(m, 0)
    assert e.value.field == "n_modes"
    with pytest.raises(VbiInputError) as e:
        assemble_bridge(BridgeSpec(spans=(10.0,), piers=(), radius=math.inf), extra_restraints=[(3.3, 1)])
    assert e.value.field == "extra_restraints"


def test_rigid_body_motions_store_no_strain_energy():
    # the unrestrained curved bridge (deck chords, piers, nodal frames): six rigid motions, K r = 0
    m = assemble_bridge(SPEC)
    dofs, F, x = m.full_dofs, m.node_frames, m.node_xyz
    kmax = np.abs(m.full_K).max()
    for k in range(3):
        th = np.eye(3)[k]
        u = np.cross(th, x - np.array([0.0, SPEC.radius, 0.0]))  # rotation about the centre of curvature
        r = np.where(
            dofs[:, 1] < 3,
            np.einsum("nij,nj->ni", F, u)[dofs[:, 0], dofs[:, 1] % 3],
            (F @ th)[dofs[:, 0], dofs[:, 1] % 3],
        )
        assert np.abs(m.full_K @ r).max() < 1e-9 * kmax * np.abs(r).max()


def test_tapered_pier_flexibility_vs_integral():
    # delta = int_0^H (H - z)^2 / (E I(z)) dz for a tip force; FE uses I at each element's mid-height
    pier = PierSpec(height=39.5, tangential_base=4.79)
    spec = BridgeSpec(
        spans=(0.5, 0.5),
        piers=(pier,),
        radius=math.inf,
        stiffness="uncracked",
        bearings=AbutmentBearings(radial=False, vertical=False, torsion=False),
    )
    m = assemble_bridge(spec)
    top = m.pier_nodes[0][-1]
    z = np.linspace(0.0, pier.height, 4001)
    for dof, attr in ((0, "inertia_tangential"), (1, "inertia_radial")):
        integrand = (pier.height - z) ** 2 / np.array([E * getattr(pier.section_at(zz), attr) for zz in z])
        exact = np.sum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(z))
        load = np.zeros(m.n_dofs)
        load[m.dof_index(top, dof)] = 1.0
        u = np.linalg.solve(m.K, load)[m.dof_index(top, dof)]
        assert rel_err(u, exact) < 2e-3


def test_mass_of_random_layouts():
    from hypothesis import given, settings, strategies as st

    @settings(max_examples=6, deadline=None)
    @given(st.lists(st.floats(8.0, 30.0), min_size=2, max_size=3), st.floats(80.0, 1e4), st.floats(5.0, 25.0))
    def check(spans, radius, height):
        piers = tuple(PierSpec(height=height, tangential_base=4.3) for _ in spans[:-1])
        spec = BridgeSpec(spans=tuple(spans), piers=piers, radius=radius, max_deck_element=3.0, pier_elements=4)
        m = assemble_bridge(spec)
        area = 0.5 * (4.0 + 4.3) * 6.0 - (0.5 * (4.0 + 4.3) - 1.0) * 5.0
        h = np.diff(m.deck_s)
        chords = np.sum(2 * radius * np.sin(h / (2 * radius)))  # straight elements span the chords
        total = MU * chords + len(piers) * 2600.0 * height * area
        np.testing.assert_allclose(m.total_mass(include_restrained=True), total, rtol=1e-10)
        assert np.all(m.eigen(3)[0] > 0)

    check()


def test_curved_span_out_of_plane_vs_closed_form():
    # circular arc, ends with w = 0, bending moment 0, twist 0: w, phi ~ sin(n pi s / L) solve the
    # coupled bending-torsion equations exactly; per n a 2 x 2 eigenproblem with
    # U = 1/2 int EI (w'' - phi/R)^2 + GJ (phi' + w'/R)^2 ds, T = 1/2 int mu w_t^2 + I_m phi_t^2 ds
    L, R = 45.0, 100.0
    spec = BridgeSpec(spans=(L,), piers=(), radius=R, stiffness="uncracked", bearings=AbutmentBearings(tangential=True))
    modal = modal_reduction(assemble_bridge(spec), 30)
    fr = np.asarray(modal.direction_fractions)
    fe = np.asarray(modal.frequencies)[fr[:, 2] + fr[:, 3] > 0.99]  # out-of-plane modes
    EI, GJ = E * IV, G * J
    exact = []
    for n in range(1, 6):
        k = n * math.pi / L
        K = EI * np.array([[k**4, k**2 / R], [k**2 / R, 1 / R**2]]) + GJ * k**2 * np.array(
            [[1 / R**2, 1 / R], [1 / R, 1.0]]
        )
        exact += list(np.sqrt(scipy.linalg.eigh(K, np.diag([MU, IM]), eigvals_only=True)) / (2 * math.pi))
    exact = np.sort(exact)[:6]
    assert rel_err(fe[0], exact[0]) < 1e-4
    np.testing.assert_allclose(fe[:6], exact, rtol=5e-3)
    straight = math.pi / (2 * L**2) * math.sqrt(EI / MU)
    assert rel_err(exact[0], straight) > 0.01  # the curvature coupling is what is being tested
