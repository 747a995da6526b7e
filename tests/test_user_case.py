"""A user's own case: a bridge file (a BridgeSpec TOML or an imported FE model), a vehicle file and a speed in
`[model]`, checked before any compute, run as a campaign whose `model.json` records the case; the modal model
of a non-reference bridge against closed forms."""

import json
import math
import re
import textwrap
from pathlib import Path

import jax
import numpy as np
import pytest

from helpers import SMALL_BRIDGE, small_bridge_system

from vbi_jax import cli
from vbi_jax._errors import VbiInputError
from vbi_jax.bridge import BridgeSpec, assemble_bridge, export_bridge, modal_reduction
from vbi_jax.campaign import CampaignConfig, campaign_scenarios, load_config, run_campaign
from vbi_jax.scenario import Case, ModelConfig, base_system, load_bridge, load_vehicle, model_case

REPO = Path(__file__).resolve().parents[1]

#: a straight 3-span bridge (32 + 48 + 32 m) on a coarse mesh, cant 0
BRIDGE3 = """\
spans = [32.0, 48.0, 32.0]
radius = inf
max_deck_element = 8.0
pier_elements = 3

[track]
cant = 0.0

[[piers]]
height = 12.0

[[piers]]
height = 14.0
"""

VEHICLE = """\
car_mass = 40000.0
secondary_damping = [0.0, 50.0e3, 35.0e3]
"""


def _campaign_toml(bridge: str, *, speed_kmh=None, extra_model: str = "", vehicle: str | None = "vehicle.toml"):
    lines = [f'bridge = "{bridge}"']
    if vehicle:
        lines.append(f'vehicle = "{vehicle}"')
    if speed_kmh is not None:
        lines.append(f"speed_kmh = {speed_kmh}")
    model = "\n".join(lines) + "\n" + extra_model
    return (
        textwrap.dedent("""
        [campaign]
        name = "user-case"
        batch = 2
        mode = "sequential"

        [model]
        """)
        + model
        + textwrap.dedent("""
        n_vehicles = 1
        f_max = 6.0
        approach_length = 10.0

        [ground]
        duration_s = 4.0
        dt = 0.01

        [scenarios.grid]
        seed = [1, 2]
        arrival_time_s = [-0.5]

        [run]
        t_end = 0.4
        """)
    )


@pytest.fixture(scope="module")
def case_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("user_case")
    (d / "bridge3.toml").write_text(BRIDGE3)
    (d / "vehicle.toml").write_text(VEHICLE)
    model = assemble_bridge(BridgeSpec.from_toml(d / "bridge3.toml"))
    export_bridge(model, d / "K.mtx", d / "M.mtx", d / "dofs.csv")
    (d / "imported.toml").write_text(
        textwrap.dedent("""
        radius = inf

        [import]
        stiffness = "K.mtx"
        mass = "M.mtx"
        dof_map = "dofs.csv"
        damping_ratio = 0.05
        damping_modes = [1, 2]

        [track]
        cant = 0.0
        """)
    )
    return d


def _modal_verb_periods(capsys, path, n):
    capsys.readouterr()
    assert cli.main(["modal", "--bridge", str(path), "--modes", str(n), "--json"]) == 0
    return np.array(json.loads(capsys.readouterr().out)["periods_s"])


def test_the_reference_case_is_every_default():
    case = model_case(ModelConfig())
    assert case.bridge.is_reference and case.vehicle is None and case.speed_kmh == 120.0
    assert case.label() == "CRH380A-type vehicles at 120 km/h on the reference curved bridge (R = 750 m)"
    assert case.label(1) == "1 CRH380A-type vehicle at 120 km/h on the reference curved bridge (R = 750 m)"
    # the mesh keys given: the same system as the keywords build
    model = ModelConfig.from_table({"n_vehicles": 1, "n_modes": 6, "max_deck_element": 6.0, "pier_elements": 4})
    a = base_system(model)
    b = small_bridge_system(n_vehicles=1, n_modes=6, approach_length=60.0)
    assert SMALL_BRIDGE == model_case(model).bridge.spec
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_files_are_checked_naming_the_file_and_field(case_dir, tmp_path):
    bad = tmp_path / "bad_bridge.toml"
    bad.write_text(BRIDGE3.replace("radius", "radus"))
    with pytest.raises(VbiInputError, match=r"bad_bridge.toml: radus: unknown key.*did you mean 'radius'"):
        load_bridge(bad)
    bad.write_text(BRIDGE3.replace("cant", "cnt"))
    with pytest.raises(VbiInputError, match=r"track.cnt: unknown key.*did you mean 'cant'"):
        load_bridge(bad)
    bad.write_text(BRIDGE3.replace("spans = [32.0, 48.0, 32.0]", "spans = [32.0, -48.0, 32.0]"))
    with pytest.raises(VbiInputError, match=r"bad_bridge.toml: spans\[1\]: expected a value > 0"):
        load_bridge(bad)
    veh = tmp_path / "bad_vehicle.toml"
    veh.write_text("car_mas = 4.0e4\n")
    with pytest.raises(VbiInputError, match=r"bad_vehicle.toml: car_mas: .*did you mean 'car_mass'"):
        load_vehicle(veh)
    veh.write_text("car_mass = -1.0\n")
    with pytest.raises(VbiInputError, match=r"bad_vehicle.toml: car_mass: expected a value >= 0"):
        load_vehicle(veh)
    imp = case_dir / "imported.toml"
    text = imp.read_text()
    for old, new, match in (
        ("stiffness =", "stifness =", r"import.stifness: unknown key.*did you mean 'stiffness'"),
        ('"M.mtx"', '"missing.mtx"', r"import.mass: file not found"),
        ("radius = inf", "radius = 750.0", r"radius: the deck nodes turn by 0 rad"),
        ("radius = inf", "radius = inf\nspans = [10.0]", r"unknown key 'spans'"),
        ("damping_modes = [1, 2]", "damping_modes = [1, 1]", r"import.damping_modes: expected two distinct"),
    ):
        bad_imp = case_dir / "bad_imported.toml"
        bad_imp.write_text(text.replace(old, new))
        with pytest.raises(VbiInputError, match=match):
            load_bridge(bad_imp)
    # [model]: the files relative to the configuration; an imported model takes no mesh key
    with pytest.raises(VbiInputError, match=r"campaign.toml: model.bridge: bridge file not found"):
        load_config_text(tmp_path, _campaign_toml("nowhere.toml"))  # checked as the configuration is read
    model = ModelConfig.from_table({"bridge": str(imp), "max_deck_element": 2.0})
    with pytest.raises(VbiInputError, match=r"model.max_deck_element: .* imported FE model"):
        model_case(model, source="c.toml")
    with pytest.raises(VbiInputError, match=r"model.speed_kmh: expected a finite value \(0, 500\] km/h"):
        load_config_text(tmp_path, _campaign_toml("b.toml", speed_kmh=600.0))


def load_config_text(folder, text):
    p = folder / "campaign.toml"
    p.write_text(text)
    return load_config(p)


def test_model_speed_is_the_default_and_a_scenario_column_wins(case_dir, tmp_path):
    cfg = load_config_text(case_dir, _campaign_toml("bridge3.toml", speed_kmh=150.0))
    assert set(campaign_scenarios(cfg)["speed_kmh"]) == {150.0}
    grid = cfg.updated({"scenarios": {"grid": {"seed": [1], "speed_kmh": [90.0, 100.0]}}})
    assert list(campaign_scenarios(grid)["speed_kmh"]) == [90.0, 100.0]

    def bare(scenarios):
        tables = {**cfg.public(), "scenarios": scenarios}
        return CampaignConfig.from_tables(tables, source=cfg.source, base_dir=cfg.base_dir)

    sampled = bare({"n": 3, "distributions": {"seed": {"dist": "integers", "low": 0, "high": 9}}})
    assert set(campaign_scenarios(sampled)["speed_kmh"]) == {150.0}
    (case_dir / "rows.csv").write_text("seed,speed_kmh\n1,80\n2,90\n")
    (case_dir / "rows_no_speed.csv").write_text("seed\n1\n2\n")
    assert list(campaign_scenarios(bare({"file": "rows.csv"}))["speed_kmh"]) == [80.0, 90.0]
    from_file = bare({"file": "rows_no_speed.csv"})
    assert list(campaign_scenarios(from_file)["speed_kmh"]) == [150.0, 150.0]


@pytest.fixture(scope="module")
def spec_campaign(case_dir):
    cfg = load_config_text(case_dir, _campaign_toml("bridge3.toml", speed_kmh=150.0))
    out = case_dir / "spec_run"
    df = run_campaign(cfg, out, progress=False)
    return df, json.loads((out / "model.json").read_text())


def test_a_campaign_of_a_users_bridge_records_its_case(case_dir, spec_campaign, capsys):
    df, record = spec_campaign
    assert len(df) == 2 and (df["status"] == 0).all()
    assert set(df["speed_kmh"]) == {150.0}
    spec = BridgeSpec.from_toml(case_dir / "bridge3.toml")
    assert record["bridge"]["kind"] == "BridgeSpec" and record["bridge"]["spec"]["spans"] == [32.0, 48.0, 32.0]
    assert record["track"]["radius_m"] == "inf" and record["track"]["cant_rad"] == 0.0
    periods = np.array(record["modes"]["periods_s"])
    n = record["modes"]["n_modes"]
    assert n == periods.size >= 2
    direct = np.asarray(modal_reduction(assemble_bridge(spec), n_modes=n).periods)
    np.testing.assert_allclose(periods, direct, rtol=1e-9)
    np.testing.assert_allclose(periods, _modal_verb_periods(capsys, case_dir / "bridge3.toml", n), rtol=1e-9)
    assert record["vehicle"]["parameters"]["car_mass"] == 40000.0
    assert record["vehicle"]["parameters"]["secondary_damping"] == [0.0, 50.0e3, 35.0e3]
    assert record["vehicle"]["parameters"]["bogie_mass"] == 2400.0  # absent from the file: the default
    assert record["speed_kmh"] == 150.0 and record["train"] == {
        "n_vehicles": 1,
        "spacing_m": 25.0,
        "front_axle_arc_length_m": 0.0,
    }


def test_an_imported_model_runs_as_its_bridgespec_does(case_dir, spec_campaign, capsys):
    cfg = load_config_text(case_dir, _campaign_toml("imported.toml", speed_kmh=150.0))
    out = case_dir / "imported_run"
    df = run_campaign(cfg, out, progress=False)
    record = json.loads((out / "model.json").read_text())
    assert record["bridge"]["kind"] == "imported"
    assert record["bridge"]["files"]["stiffness"]["file"].endswith("K.mtx")
    assert len(record["bridge"]["files"]["mass"]["sha256"]) == 64
    periods = np.array(record["modes"]["periods_s"])
    ref_df, ref = spec_campaign
    np.testing.assert_allclose(periods, ref["modes"]["periods_s"], rtol=1e-8)
    np.testing.assert_allclose(
        periods, _modal_verb_periods(capsys, case_dir / "imported.toml", periods.size), rtol=1e-9
    )
    # the same bridge, the same responses (the matrices' round trip only)
    assert (df["status"] == 0).all()
    for col in ("derailment_v1", "offload_v1", "midspan_vertical_peak_mm", "deck_vertical_peak_mm"):
        np.testing.assert_allclose(df[col], ref_df[col], rtol=1e-5)


def test_a_straight_single_span_against_closed_forms(tmp_path):
    # simply supported in bending (both rotations free), fixed in torsion and along the deck at both ends:
    # omega_n = (n pi / L)^2 sqrt(E I / m) (vertical, lateral), (n pi / L) sqrt(G J / I_m) (torsion),
    # (n pi / L) sqrt(E A / m) (axial)
    path = tmp_path / "span.toml"
    path.write_text(
        textwrap.dedent("""
        spans = [40.0]
        radius = inf
        max_deck_element = 1.0
        stiffness = "uncracked"
        piers = []

        [bearings]
        tangential = true
        """)
    )
    bridge = load_bridge(path)
    spec = bridge.spec
    modal = bridge.modal(n_modes=12)
    f = np.asarray(modal.frequencies)
    kind = np.argmax(np.asarray(modal.direction_fractions), axis=1)  # longitudinal, radial, vertical, torsional
    L, m, Im = spec.length, spec.deck_mass_per_length, spec.deck_torsional_mass
    E = spec.deck_material.youngs_modulus
    G = E / (2 * (1 + spec.deck_material.poisson_ratio))
    d = spec.deck
    closed = [(2, (n * math.pi / L) ** 2 * math.sqrt(E * d.inertia_vertical / m) / (2 * math.pi)) for n in (1, 2, 3)]
    closed += [(1, (math.pi / L) ** 2 * math.sqrt(E * d.inertia_horizontal / m) / (2 * math.pi))]
    closed += [(3, n * math.pi / L * math.sqrt(G * d.torsion_constant / Im) / (2 * math.pi)) for n in (1, 2)]
    closed += [(0, math.pi / L * math.sqrt(E * d.area / m) / (2 * math.pi))]
    for direction, fc in closed:
        i = int(np.argmin(np.abs(f - fc) + 1e9 * (kind != direction)))
        assert kind[i] == direction
        assert abs(f[i] / fc - 1) < 5e-3, (direction, f[i], fc)


def test_a_case_in_python_builds_the_campaigns_system(case_dir):
    bridge = load_bridge(case_dir / "bridge3.toml")
    case = Case(bridge=bridge, vehicle=load_vehicle(case_dir / "vehicle.toml"), speed_kmh=150.0)
    assert case.label().endswith("on the bridge bridge3.toml (32 + 48 + 32 m, straight)")
    system = case.coupled_system(n_vehicles=1, f_max=6.0, approach_length=10.0)
    cfg = load_config_text(case_dir, _campaign_toml("bridge3.toml", speed_kmh=150.0))
    same = base_system(cfg.model, cfg.base_dir)
    for x, y in zip(jax.tree_util.tree_leaves(system), jax.tree_util.tree_leaves(same)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert float(system.train.speed) == 150.0 / 3.6 and float(system.train.vehicle.car_mass) == 40000.0


def test_the_verbs_refuse_a_bad_case_file_before_compute(case_dir, tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("car_mas = 4.0e4\n")
    for argv in (
        ["demo", "--vehicle", str(bad), "--out", str(tmp_path / "demo")],
        ["demo", "--bridge", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "demo")],
        ["study", "no-earthquake", "--vehicle", str(bad), "--out", str(tmp_path / "study")],
        ["bench", "--quick", "--bridge", str(bad), "--out", str(tmp_path / "bench.json")],
    ):
        assert cli.main(argv) == 2, argv
        err = capsys.readouterr().err
        assert "did you mean 'car_mass'" in err or "not found" in err or "unknown key" in err, (argv, err)
    assert not (tmp_path / "demo").exists() and not (tmp_path / "study").exists()
    # a study that runs no coupled system takes no case
    assert cli.main(["study", "modes", "--bridge", str(case_dir / "bridge3.toml"), "--out", str(tmp_path / "m")]) == 2
    assert "do not apply to this study" in capsys.readouterr().err


def test_sensitivity_and_bench_take_the_case_files(case_dir, monkeypatch):
    from vbi_jax._verbs._bench_case import CASE_ENVIRONMENT, paper_campaign_tables, paper_system
    from vbi_jax.sensitivity import SensitivityConfig

    cfg = SensitivityConfig.from_tables({"model": {"n_vehicles": 1}}, base_dir=str(case_dir))
    cased = cfg.with_case_files(bridge=case_dir / "imported.toml", vehicle=case_dir / "vehicle.toml")
    case = model_case(cased.model, cased.base_dir)
    assert case.bridge.imported is not None and float(case.vehicle.car_mass) == 40000.0
    with pytest.raises(VbiInputError, match="--bridge: file not found"):
        cfg.with_case_files(bridge=case_dir / "missing.toml")
    monkeypatch.setenv(CASE_ENVIRONMENT["bridge"], str(case_dir / "bridge3.toml"))
    assert paper_campaign_tables()["model"]["bridge"] == str(case_dir / "bridge3.toml")
    system = paper_system(n_vehicles=1, n_modes=4)
    assert math.isclose(float(system.modal.length), 112.0) and float(system.track.curvature) == 0.0


def test_the_demo_runs_and_names_a_users_case(case_dir, tmp_path, capsys):
    out = tmp_path / "demo"
    argv = ["demo", "--bridge", str(case_dir / "bridge3.toml"), "--vehicle", str(case_dir / "vehicle.toml")]
    argv += ["--vehicles", "1", "--speed", "250", "--out", str(out), "--no-progress"]
    assert cli.main(argv) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith(
        "vbi-jax demo: 1 vehicle (vehicle.toml) at 250 km/h on the bridge bridge3.toml (32 + 48 + 32 m, straight)"
    ), first
    summary = json.loads((out / "summary.json").read_text())
    assert summary["case"].startswith("vehicles (vehicle.toml) at 250 km/h on the bridge bridge3.toml")


def _readme_files() -> dict:
    """The files of README's "Your own bridge" section: each ```toml block whose first line names its file."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text.split("## Your own bridge", 1)[1].split("\n## ", 1)[0]
    files = {}
    for block in re.findall(r"```toml\n(.*?)```", section, flags=re.DOTALL):
        name = re.match(r"# (\S+\.toml)", block)
        if name:
            files[name.group(1)] = block
    return files


def _write_station(folder, name, seed):
    rng = np.random.default_rng(seed)
    t = np.arange(500) * 0.01
    folder.mkdir(parents=True)
    for comp, col, scale in (("H1", "acc_g", 0.15), ("H2", "acc_g", 0.1), ("V", "acc_gal", 60.0)):
        a = scale * np.sin(2 * np.pi * rng.uniform(1.0, 4.0) * t) * np.exp(-0.5 * t)
        lines = [f"time_s,{col}"] + [f"{x:.4f},{y:.8f}" for x, y in zip(t, a)]
        (folder / f"{name}_{comp}.csv").write_text("\n".join(lines) + "\n")


def test_the_readme_example_runs_end_to_end(tmp_path, capsys):
    files = _readme_files()
    assert set(files) == {"bridge3.toml", "vehicle.toml", "imported.toml", "campaign.toml"}
    for name, body in files.items():
        (tmp_path / name).write_text(body)
    for i, station in enumerate(("StationA", "StationB")):
        _write_station(tmp_path / "records" / station, station, i)
    cfg = load_config(tmp_path / "campaign.toml")
    assert cfg.model.speed_kmh == 250.0 and cfg.model.n_vehicles == 8  # the README's case, checked as given
    small = cfg.updated(  # small settings: 1 vehicle, modes to 6 Hz, 3 scenarios over 0.4 s
        {
            "model": {"n_vehicles": 1, "f_max": 6.0, "approach_length": 10.0},
            "ground": {"duration_s": 4.0, "dt": 0.01},
            "scenarios": {"n": 3},
            "run": {"t_end": 0.4},
        }
    )
    small = small.updated(
        {
            "scenarios": {
                "distributions": {**cfg.scenarios.distributions, "arrival_time_s": {"dist": "constant", "value": -0.5}}
            }
        }
    )
    out = tmp_path / "vbi_out" / "bridge3"
    df = run_campaign(small, out, progress=False)
    assert len(df) == 3 and (df["status"] == 0).all(), df["status"].tolist()
    assert set(df["record"]) <= {"StationA", "StationB"} and set(df["speed_kmh"]) == {250.0}
    record = json.loads((out / "model.json").read_text())
    periods = np.array(record["modes"]["periods_s"])
    spec = BridgeSpec.from_toml(tmp_path / "bridge3.toml")
    assert spec.spans == (32.0, 48.0, 32.0) and math.isinf(spec.radius)
    direct = np.asarray(modal_reduction(assemble_bridge(spec), n_modes=periods.size).periods)
    np.testing.assert_allclose(periods, direct, rtol=1e-9)
    np.testing.assert_allclose(periods, _modal_verb_periods(capsys, tmp_path / "bridge3.toml", periods.size), rtol=1e-9)
    assert record["vehicle"]["parameters"]["car_mass"] == 42000.0 and record["speed_kmh"] == 250.0
    assert record["vehicle"]["source"].endswith("vehicle.toml")
    # the README's imported model: the same bridge exported as matrices
    export_bridge(assemble_bridge(spec), tmp_path / "K.mtx", tmp_path / "M.mtx", tmp_path / "dofs.csv")
    imported = load_bridge(tmp_path / "imported.toml")
    np.testing.assert_allclose(np.asarray(imported.modal(n_modes=periods.size).periods), direct, rtol=1e-8)


def test_a_campaign_resumed_with_a_changed_bridge_file_is_refused(case_dir, spec_campaign):
    cfg = load_config_text(case_dir, _campaign_toml("bridge3.toml", speed_kmh=150.0))
    out = case_dir / "spec_run"
    assert len(run_campaign(cfg, out, progress=False, max_chunks=0)) == 2  # the same case: resumed
    changed = case_dir / "bridge3_changed.toml"
    changed.write_text(BRIDGE3.replace("height = 14.0", "height = 15.0"))
    (case_dir / "bridge3.toml").rename(case_dir / "bridge3_original.toml")
    changed.rename(case_dir / "bridge3.toml")
    try:
        cfg = load_config_text(case_dir, _campaign_toml("bridge3.toml", speed_kmh=150.0))
        with pytest.raises(VbiInputError, match=r"model: the case differs in 'bridge'.*new folder"):
            run_campaign(cfg, out, progress=False, max_chunks=0)
    finally:
        (case_dir / "bridge3.toml").rename(changed)
        (case_dir / "bridge3_original.toml").rename(case_dir / "bridge3.toml")


def test_the_mesh_keys_given_override_the_bridge_files_and_only_then(case_dir):
    path = str(case_dir / "bridge3.toml")
    spec = model_case(ModelConfig.from_table({"bridge": path})).bridge.spec
    assert (spec.max_deck_element, spec.pier_elements, spec.stiffness) == (8.0, 3, "effective")  # the file's
    given = ModelConfig.from_table({"bridge": path, "max_deck_element": 4.0, "stiffness": "uncracked"})
    spec = model_case(given).bridge.spec
    assert (spec.max_deck_element, spec.pier_elements, spec.stiffness) == (4.0, 3, "uncracked")


def test_the_bridge_only_study_of_an_imported_model_equals_its_bridgespecs(case_dir, tmp_path, capsys):
    peaks = {}
    for name in ("bridge3.toml", "imported.toml"):
        argv = ["study", "bridge-seismic", "--bridge", str(case_dir / name), "--no-plot", "--json"]
        assert cli.main([*argv, "--out", str(tmp_path / name), "--records", str(tmp_path / "none")]) == 0
        peaks[name] = json.loads(capsys.readouterr().out)
    a, b = peaks["bridge3.toml"], peaks["imported.toml"]
    assert b["stiffness"] == "imported" and a["stiffness"] == "effective"
    keys = [k for k, v in a.items() if k.startswith(("bridge_only_", "with_0.3Q_")) and isinstance(v, float)]
    assert len(keys) >= 4
    for k in keys:
        assert b[k] == pytest.approx(a[k], rel=1e-5, abs=1e-12), k
    assert cli.main(["study", "bridge-seismic", "--vehicle", str(case_dir / "vehicle.toml")]) == 2
    assert "--vehicle does not apply" in capsys.readouterr().err
