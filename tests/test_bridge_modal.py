"""Modal reduction, mode shapes at deck points, the mode table and the `vbi-jax modal` verb."""

from __future__ import annotations

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from helpers import rel_err
from vbi_jax.bridge import (
    AbutmentBearings,
    BridgeSpec,
    ModalBridge,
    PierSpec,
    assemble_bridge,
    deck_point_modes,
    modal_reduction,
    mode_table,
)

SMALL = BridgeSpec(
    spans=(20.0, 25.0, 20.0),
    piers=(PierSpec(height=12.0), PierSpec(height=15.0)),
    radius=120.0,
    max_deck_element=2.5,
    pier_elements=8,
)


@pytest.fixture(scope="module")
def ref():
    model = assemble_bridge(BridgeSpec())
    modal, phi = modal_reduction(model, 12, keep_full=True)
    return model, modal, phi


@pytest.fixture(scope="module")
def small():
    model = assemble_bridge(SMALL)
    return model, *modal_reduction(model, 20, keep_full=True)


def test_modal_bridge_fields(ref):
    model, modal, phi = ref
    assert isinstance(modal, ModalBridge)
    m = 12
    assert modal.omega.shape == (m,) and modal.deck_modes.shape == (m, model.deck_s.size, 6)
    assert modal.participation.shape == (m, 3) and phi.shape == (model.n_dofs, m)
    np.testing.assert_allclose(phi.T @ model.M @ phi, np.eye(m), atol=1e-10)
    np.testing.assert_allclose(np.diag(phi.T @ model.K @ phi), np.asarray(modal.omega) ** 2, rtol=1e-8)
    # zeta from Rayleigh: 5 % in modes 1 and 2, equal to the modal projection of C
    np.testing.assert_allclose(np.asarray(modal.zeta[:2]), 0.05, rtol=1e-8)
    np.testing.assert_allclose(
        np.diag(phi.T @ model.C @ phi) / (2 * np.asarray(modal.omega)), np.asarray(modal.zeta), rtol=1e-8
    )
    np.testing.assert_allclose(np.asarray(modal.participation), phi.T @ model.M @ model.influence, rtol=1e-12)
    assert float(modal.length) == pytest.approx(207.0)


def test_effective_masses_sum_to_total_with_all_modes():
    # completeness of the modes: sum of Gamma^2 over all modes = r^T M r (a conservation law)
    spec = BridgeSpec(
        spans=(10.0, 12.0), piers=(PierSpec(height=6.0),), radius=50.0, max_deck_element=2.0, pier_elements=3
    )
    model = assemble_bridge(spec)
    modal = modal_reduction(model, model.n_dofs)
    np.testing.assert_allclose(np.asarray(modal.effective_mass.sum(0)), model.total_mass(), rtol=1e-8)
    np.testing.assert_allclose(np.asarray(modal.cumulative_mass_fractions[-1]), 1.0, rtol=1e-8)


def test_truncation_by_frequency(ref):
    model, modal, _ = ref
    cut = modal_reduction(model, f_max=6.0)
    f = np.asarray(modal.frequencies)
    assert cut.n_modes == int(np.sum(f <= 6.0))
    np.testing.assert_allclose(np.asarray(cut.omega), np.asarray(modal.omega[: cut.n_modes]), rtol=1e-9)


def test_point_modes_equal_nodal_values(small):
    model, modal, phi = small
    f = jax.jit(deck_point_modes)
    for k in (0, 3, 9, model.deck_s.size - 1):
        got = np.asarray(f(modal, model.deck_s[k]))
        np.testing.assert_allclose(got, np.asarray(modal.deck_modes[:, k, :4]), atol=1e-14)
        # offset rule at the node from the nodal values: u + rot x (0, lat, h)
        lat, h = -2.5, 2.0
        d = np.asarray(modal.deck_modes[:, k])
        want = np.stack(
            [d[:, 0] + d[:, 4] * h - d[:, 5] * lat, d[:, 1] - d[:, 3] * h, d[:, 2] + d[:, 3] * lat, d[:, 3]], -1
        )
        np.testing.assert_allclose(np.asarray(f(modal, model.deck_s[k], lat, h)), want, atol=1e-14)
    # the deck-frame values are the nodal DOFs of the full mode matrix (built model: nodal frame = deck frame)
    k = 5
    node = model.deck_nodes[k]
    rows = [model.dof_index(node, j) for j in range(6)]
    np.testing.assert_allclose(np.asarray(modal.deck_modes[:, k]), phi[rows].T, atol=1e-15)
    assert float(jnp.abs(deck_point_modes(modal, -1.0)).max()) == 0.0
    assert float(jnp.abs(deck_point_modes(modal, model.length + 1.0)).max()) == 0.0


def test_point_modes_derivative_matches_finite_differences(small):
    model, modal, _ = small
    f = jax.jit(lambda s: deck_point_modes(modal, s, -2.5, 2.0))
    d1 = jax.jit(jax.jacfwd(f))
    d2 = jax.jit(jax.jacfwd(jax.jacfwd(f)))
    for s in (7.3, 31.1, 52.45):
        h = 1e-4
        fd1 = (f(s + h) - f(s - h)) / (2 * h)
        fd2 = (f(s + h) - 2 * f(s) + f(s - h)) / h**2
        scale1 = float(jnp.abs(d1(s)).max())
        assert np.all(np.isfinite(np.asarray(d1(s)))) and np.all(np.isfinite(np.asarray(d2(s))))
        assert float(jnp.abs(d1(s) - fd1).max()) < 1e-6 * scale1
        assert float(jnp.abs(d2(s) - fd2).max()) < 1e-3 * float(jnp.abs(d2(s)).max())
    # vmap over s
    ss = jnp.linspace(0.0, model.length, 7)
    assert jax.vmap(f)(ss).shape == (7, modal.n_modes, 4)


def test_point_modes_slope_is_nodal_rotation():
    # straight deck: du_z/ds = -rot_n and du_n/ds = rot_z at the nodes (Hermitian interpolation)
    model = assemble_bridge(BridgeSpec(radius=math.inf, max_deck_element=3.0))
    modal = modal_reduction(model, 8)
    g = jax.jit(jax.jacfwd(lambda s: deck_point_modes(modal, s)))
    for k in (4, 20, 37):
        s = float(model.deck_s[k]) + 1e-9  # inside the element to the right
        d = np.asarray(g(s))
        nod = np.asarray(modal.deck_modes[:, k])
        np.testing.assert_allclose(d[:, 2], -nod[:, 4], atol=1e-8 * np.abs(nod[:, 4]).max())
        np.testing.assert_allclose(d[:, 1], nod[:, 5], atol=1e-8 * np.abs(nod[:, 5]).max())


def _hand_modal(deck, model):
    n = deck.shape[0]
    z = jnp.zeros((n, 3))
    return ModalBridge(
        omega=jnp.ones(n),
        zeta=jnp.zeros(n),
        deck_modes=jnp.asarray(deck),
        deck_s=jnp.asarray(model.deck_s),
        deck_psi=jnp.asarray(model.deck_psi),
        participation=z,
        effective_mass=z,
        total_mass=jnp.ones(3),
        direction_fractions=jnp.zeros((n, 4)),
        length=jnp.asarray(model.length),
    )


def test_rigid_motions_are_interpolated_exactly():
    # curved deck, rigid translations in X, Y, Z: at any s the point moves by (cos psi, -sin psi, 0) etc.
    model = assemble_bridge(SMALL)
    deck = model.deck_dofs(model.influence.T)  # (3, nd, 6); bearings' restrained DOFs are zero there
    full = np.zeros((3, model.deck_s.size, 6))
    for d in range(3):
        full[d, :, :3] = np.einsum(
            "kij,j->ki",
            np.stack(
                [
                    np.stack([np.cos(model.deck_psi), np.sin(model.deck_psi), 0 * model.deck_psi], -1),
                    np.stack([-np.sin(model.deck_psi), np.cos(model.deck_psi), 0 * model.deck_psi], -1),
                    np.tile([0.0, 0.0, 1.0], (model.deck_s.size, 1)),
                ],
                1,
            ),
            np.eye(3)[d],
        )
    np.testing.assert_allclose(deck[:, 1:-1], full[:, 1:-1], atol=1e-15)
    modal = _hand_modal(full, model)
    R = SMALL.radius
    for s in (3.3, 20.0, 41.7, 64.9):
        psi = (s - SMALL.length / 2) / R
        got = np.asarray(deck_point_modes(modal, s, -2.5, 2.0))
        want = np.array([[np.cos(psi), -np.sin(psi), 0, 0], [np.sin(psi), np.cos(psi), 0, 0], [0, 0, 1, 0]])
        np.testing.assert_allclose(got, want, atol=1e-12)


def test_offset_rule_hand_built():
    # straight deck; mode 1: uniform twist 0.01 rad; mode 2: rigid rotation 0.01 rad about the vertical at s = 0
    model = assemble_bridge(
        BridgeSpec(
            spans=(20.0,), piers=(), radius=math.inf, max_deck_element=5.0, bearings=AbutmentBearings(tangential=True)
        )
    )
    nd = model.deck_s.size
    deck = np.zeros((2, nd, 6))
    deck[0, :, 3] = 0.01
    deck[1, :, 5] = 0.01
    deck[1, :, 1] = 0.01 * model.deck_s
    modal = _hand_modal(deck, model)
    lat, h, s = -2.5, 2.0, 7.0
    got = np.asarray(deck_point_modes(modal, s, lat, h))
    np.testing.assert_allclose(got[0], [0.0, -0.01 * h, 0.01 * lat, 0.01], atol=1e-15)
    np.testing.assert_allclose(got[1], [-0.01 * lat, 0.01 * s, 0.0, 0.0], atol=1e-14)


def test_mode_table_and_directions(ref):
    model, modal, _ = ref
    tab = mode_table(modal)
    assert list(tab["mode"]) == list(range(1, 13))
    np.testing.assert_allclose(tab["period_s"] * tab["frequency_hz"], 1.0, rtol=1e-12)
    assert tab["period_s"].is_monotonic_decreasing
    # the first mode is radial, the longitudinal one carries most X mass (piers in bending)
    assert tab["direction"][0] == "radial"
    assert tab["frac_Y"][0] > 0.5
    kx = int(np.argmax(tab["frac_X"]))
    assert tab["direction"][kx] == "longitudinal" and tab["frac_X"][kx] > 0.8
    assert set(tab["direction"]) <= {"vertical", "radial", "longitudinal", "torsional"}
    assert {"vertical", "torsional"} <= set(tab["direction"])
    np.testing.assert_allclose(tab["cum_Y"].iloc[-1], tab["frac_Y"].sum(), rtol=1e-12)


def test_cli_modal_json(capsys):
    from vbi_jax.cli import main

    assert main(["modal", "--modes", "6", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    T = out["periods_s"]
    assert len(T) == 6 and all(a > b for a, b in zip(T, T[1:]))
    modal = modal_reduction(assemble_bridge(BridgeSpec()), 6)
    np.testing.assert_allclose(T, np.asarray(modal.periods), rtol=1e-10)
    assert len(out["frequencies_hz"]) == 6 and len(out["descriptions"]) == 6
    assert rel_err(out["frequencies_hz"][0] * T[0], 1.0) < 1e-12


def test_cli_modal_text_and_bridge_file(capsys, tmp_path):
    from vbi_jax.cli import main

    path = tmp_path / "b.toml"
    SMALL.to_toml(path)
    assert main(["modal", "--modes", "3", "--stiffness", "uncracked", "--bridge", str(path)]) == 0
    text = capsys.readouterr().out
    T0 = float(np.asarray(modal_reduction(assemble_bridge(SMALL.replace(stiffness="uncracked")), 3).periods)[0])
    assert f"{T0:8.4f}" in text and "uncracked" in text
    bad = tmp_path / "bad.toml"
    bad.write_text("radius = -3.0\n")
    assert main(["modal", "--bridge", str(bad)]) == 2
    assert "radius" in capsys.readouterr().err


def test_deck_displacement_of_full_vector_matches_modes(small):
    # expanding modal coordinates to all FE DOFs and back to a deck point equals the modal evaluation
    model, modal, phi = small
    q = np.linspace(1.0, -0.5, modal.n_modes) * 1e-3
    u = phi @ q
    s = [0.0, 11.3, 32.5, 64.99]
    got = model.deck_displacement(u, s, -2.5, 2.0)
    f = jax.vmap(lambda si: deck_point_modes(modal, si, -2.5, 2.0))
    want = np.einsum("smc,m->sc", np.asarray(f(jnp.asarray(s))), q)
    assert got.shape == (4, 4)
    np.testing.assert_allclose(got, want, atol=1e-14)
    both = model.deck_displacement(np.stack([u, 2 * u]), s)
    assert both.shape == (2, 4, 4)
    np.testing.assert_allclose(both[1], 2 * both[0], rtol=1e-12)
