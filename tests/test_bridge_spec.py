"""BridgeSpec: defaults = reference/bridge.md, TOML round trip, validation naming the field."""

from __future__ import annotations

import math
from importlib import resources

import numpy as np
import pytest

from vbi_jax import VbiInputError
from vbi_jax.bridge import BridgeSpec, DeckSection, Material, PierSpec, TrackSpec, hollow_rectangle


def test_defaults_are_the_reference_bridge():
    s = BridgeSpec()
    assert s == BridgeSpec.reference()
    assert s.spans == (36.0, 45.0, 45.0, 45.0, 36.0) and s.length == 207.0 and s.radius == 750.0
    assert s.pier_positions == (36.0, 81.0, 126.0, 171.0)
    assert [p.height for p in s.piers] == [19.0, 39.5, 37.5, 13.5]
    assert [p.tangential_base for p in s.piers] == [4.38, 4.79, 4.75, 4.27]
    # bridge.md: pier heights follow H = 50 (b_bottom - 4.0), the 1:100 batter on each face
    for p in s.piers:
        assert p.height == pytest.approx(50 * (p.tangential_base - 4.0))
    assert s.deck_mass_per_length == pytest.approx(46320.0, rel=1e-12)
    assert s.deck_torsional_mass == pytest.approx(720378.0, rel=1e-12)
    assert s.deck_material.shear_modulus == pytest.approx(34.5e9 / 2.4, rel=1e-14)
    assert s.track.lateral == -2.5 and s.track.rail_height == 2.0 and s.track.cant == 0.105
    assert s.bearings.restrained_local_dofs() == (1, 2, 3)  # radial, vertical, torsion


def test_shipped_toml_equals_default():
    path = resources.files("vbi_jax") / "data" / "reference_bridge.toml"
    with resources.as_file(path) as p:
        assert BridgeSpec.from_toml(p) == BridgeSpec()


def test_toml_round_trip_of_modified_spec(tmp_path):
    s = BridgeSpec(
        spans=(30.0, 40.0),
        radius=math.inf,
        stiffness="uncracked",
        torsional_mass=5e5,
        piers=(PierSpec(height=12.0, position=31.5, tangential_base=4.2),),
        track=TrackSpec(outward_offset=-2.5),
        deck=DeckSection(area=10.0),
    )
    p = tmp_path / "b.toml"
    s.to_toml(p)
    assert BridgeSpec.from_toml(p) == s
    assert s.replace(radius=500.0).radius == 500.0 and s.replace(radius=500.0).spans == s.spans


def test_hollow_rectangle_against_grid_integration():
    b, d, t = 4.38, 6.0, 0.5
    sec = hollow_rectangle(b, d, t)
    n = 2000
    x = (np.arange(n) + 0.5) / n * b - b / 2  # along the tangent
    y = (np.arange(n) + 0.5) / n * d - d / 2  # radial
    X, Y = np.meshgrid(x, y, indexing="ij")
    solid = (np.abs(X) > b / 2 - t) | (np.abs(Y) > d / 2 - t)
    dA = (b / n) * (d / n)
    assert sec.area == pytest.approx(solid.sum() * dA, rel=2e-3)
    assert sec.inertia_tangential == pytest.approx((solid * X**2).sum() * dA, rel=2e-3)
    assert sec.inertia_radial == pytest.approx((solid * Y**2).sum() * dA, rel=2e-3)
    # Bredt for a thin square tube: J = t a^3 with a the mid-line side
    assert hollow_rectangle(2.05, 2.05, 0.05).torsion_constant == pytest.approx(0.05 * 2.0**3, rel=1e-12)


def test_taper_linear_in_height():
    p = PierSpec(height=20.0, tangential_base=4.8)
    assert p.section_at(0.0).tangential == pytest.approx(4.8)
    assert p.section_at(20.0).tangential == pytest.approx(4.0)
    assert p.section_at(5.0).tangential == pytest.approx(4.6)


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: BridgeSpec(spans=(36.0, -45.0, 45.0, 45.0, 36.0)), "spans[1]"),
        (lambda: BridgeSpec(spans=()), "spans"),
        (lambda: BridgeSpec(radius=-750.0), "radius"),
        (lambda: BridgeSpec(radius=20.0), "radius"),
        (lambda: BridgeSpec(piers=BridgeSpec().piers[:3]), "piers"),
        (lambda: BridgeSpec(spans=(100.0,), piers=(PierSpec(height=10.0, position=120.0),)), "piers[0].position"),
        (
            lambda: BridgeSpec(
                spans=(100.0,), piers=(PierSpec(height=10.0, position=60.0), PierSpec(height=10.0, position=40.0))
            ),
            "piers[1].position",
        ),
        (lambda: PierSpec(height=10.0, wall_thickness=2.5), "wall_thickness"),
        (lambda: PierSpec(height=0.0), "height"),
        (lambda: PierSpec(height=10.0, tangential_base=-1.0), "tangential_base"),
        (lambda: DeckSection(area=0.0), "area"),
        (lambda: DeckSection(inertia_vertical=-29.87), "inertia_vertical"),
        (lambda: Material(youngs_modulus=-1.0), "youngs_modulus"),
        (lambda: Material(poisson_ratio=0.6), "poisson_ratio"),
        (lambda: BridgeSpec(stiffness="cracked"), "stiffness"),
        (lambda: BridgeSpec(damping_modes=(1, 1)), "damping_modes"),
        (lambda: BridgeSpec(damping_ratio=1.5), "damping_ratio"),
        (lambda: BridgeSpec(max_deck_element=0.0), "max_deck_element"),
        (lambda: BridgeSpec(pier_elements=0), "pier_elements"),
        (lambda: BridgeSpec(effective_pier_flexure_factor=2.0), "effective_pier_flexure_factor"),
        (lambda: BridgeSpec(superimposed_mass=-1.0), "superimposed_mass"),
        (lambda: TrackSpec(cant=1.0), "cant"),
    ],
)
def test_bad_input_names_the_field(make, field):
    with pytest.raises(VbiInputError) as e:
        make()
    assert e.value.field == field
    assert isinstance(e.value, ValueError)


def test_bad_toml_names_file_and_field(tmp_path):
    p = tmp_path / "b.toml"
    text = (resources.files("vbi_jax") / "data" / "reference_bridge.toml").read_text()
    p.write_text(text.replace("wall_thickness = 0.5", "wall_thickness = 3.5", 2))
    with pytest.raises(VbiInputError) as e:
        BridgeSpec.from_toml(p)
    assert e.value.field == "piers[0].wall_thickness" and str(p) in str(e.value)
    p.write_text("spans = [10.0]\npiers = []\nwidth = 3.0\n")
    with pytest.raises(VbiInputError) as e:
        BridgeSpec.from_toml(p)
    assert e.value.field == "width"
    p.write_text("[deck]\narea = 'big'\n")
    with pytest.raises(VbiInputError) as e:
        BridgeSpec.from_toml(p)
    assert e.value.field == "deck.area"
    p.write_text("spans = [10.0\n")
    with pytest.raises(VbiInputError, match="TOML"):
        BridgeSpec.from_toml(p)
    with pytest.raises(VbiInputError, match="not found"):
        BridgeSpec.from_toml(tmp_path / "none.toml")
