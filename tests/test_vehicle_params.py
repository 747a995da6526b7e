"""Vehicle parameter sets, TOML files and input validation (no compute)."""

from __future__ import annotations

import jax.numpy as jnp
import pytest

import vbi_jax

from vbi_jax._errors import VbiInputError
from vbi_jax.track import Track
from vbi_jax.vehicle import Train, VehicleParameters, simulate_embankment, vehicle_parameters


def test_shipped_sets_match_reference_values():
    p = vehicle_parameters("crh380a")
    assert float(p.total_mass) == pytest.approx(43862.5 + 2 * 2400 + 4 * 1850)
    assert float(p.nominal_wheel_load) == pytest.approx(56062.5 * vbi_jax.GRAVITY / 8)
    assert tuple(map(float, p.primary_stiffness)) == (14.68e6, 6.47e6, 1.176e6)
    assert float(p.car_height) == 1.70 and float(p.secondary_bottom_height) == 0.89
    m = vehicle_parameters("manchester")
    assert float(m.car_mass) == 32000.0 and float(m.half_bogie_spacing) == 9.5
    assert float(m.contact.wheel_radius) == pytest.approx(0.46)  # contact follows the vehicle's wheel
    pi = vehicle_parameters("Pioneer")
    assert float(pi.primary_stiffness[2]) == 1.04e6 and float(pi.car_inertia[1]) == 1.0644e6
    # the default constructor is the CRH380A-type set
    d = VehicleParameters()
    assert float(d.car_mass) == float(p.car_mass) and float(d.yaw_damper_damping) == float(p.yaw_damper_damping)


def test_from_toml_roundtrip_and_contact_table(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text("car_mass = 40000.0\nhalf_wheelbase = 1.3\n[contact]\nmu = 0.25\n")
    p = VehicleParameters.from_toml(f)
    assert float(p.car_mass) == 40000.0 and float(p.half_wheelbase) == 1.3
    assert float(p.contact.mu) == 0.25 and float(p.bogie_mass) == 2400.0


@pytest.mark.parametrize(
    "text, field",
    [
        ("car_mass = -1.0\n", "car_mass"),
        ("primary_stiffness = [1.0, -2.0, 3.0]\n", "primary_stiffness[1]"),
        ("half_wheelbase = 9.0\n", "half_wheelbase"),
        ("half_bogie_spacing = 12.0\n", "vehicle_length"),
        ("carmass = 1.0\n", "carmass"),
        ("primary_stiffness = 1.0\n", "primary_stiffness"),
    ],
)
def test_bad_toml_values_name_the_field(tmp_path, text, field):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(VbiInputError) as e:
        VehicleParameters.from_toml(f)
    assert field in str(e.value) and str(f) in str(e.value)


def test_bad_names_and_speeds():
    with pytest.raises(VbiInputError, match="unknown vehicle set"):
        vehicle_parameters("ice3")
    with pytest.raises(VbiInputError, match="speed"):
        Train.make(speed=0.0)
    with pytest.raises(VbiInputError, match="speed"):
        simulate_embankment(
            Train.make(n_vehicles=1), Track.straight(), speed=-3.0, duration=0.1, heading_reference_s=0.0
        )
    with pytest.raises(VbiInputError, match="spacing"):
        Train.make(spacing=10.0)
    with pytest.raises(VbiInputError, match="file not found"):
        VehicleParameters.from_toml("no/such/file.toml")
    bad = VehicleParameters(bogie_mass=jnp.asarray(-5.0))
    with pytest.raises(VbiInputError, match="bogie_mass"):
        bad.validate()
