"""The wheel-rail contact as part of a user's case: a vehicle file's `[contact]` table (the model, the wheel and
rail profiles, the rail inclination, gauge and back-to-back), `[model] contact` and the verbs' `--contact`,
checked before any compute with errors that name the file and the key; `model.json`'s record of the contact;
the profile model's tables built once per case and process, and pickled with the set-up for the workers.

The profile tables here are built on a grid of 0.2 mm instead of the default 0.02 mm (`COARSE_STEP`, some
2 s instead of 12 s on 2 cores): the tests check what reaches the tables, not the tables. The coupled verbs
demo and sensitivity run up to `build_coupled_system`, which is given the profile model's vehicle; a tiny
campaign runs it to the end."""

from __future__ import annotations

import functools
import hashlib
import json
import pickle
import textwrap
from pathlib import Path

import numpy as np
import pytest

from contact_benchmark import contact_dir

import vbi_jax._verbs._bench as bench
import vbi_jax.studies as studies
import vbi_jax.studies._vehicle as embankment
from vbi_jax._errors import VbiInputError
from vbi_jax._verbs._bench_case import CASE_ENVIRONMENT, case_files, paper_campaign_tables
from vbi_jax._verbs._contact_option import CONTACT_CHOICES
from vbi_jax.campaign import load_config
from vbi_jax.cli import main
from vbi_jax.contact import ContactParameters, s1002_wheel
from vbi_jax.contact._params import CONTACT_MODELS
from vbi_jax.scenario import (
    CONTACT_MODEL_NAMES,
    CONTACT_PARAMETER_NAMES,
    MODEL_RECORD,
    ContactCase,
    ModelConfig,
    case_from_files,
    case_record,
    load_vehicle,
    model_case,
    read_vehicle_file,
    write_case_record,
)
from vbi_jax.scenario import _contact
from vbi_jax.sensitivity import EXAMPLE_SENSITIVITY_CONFIG
from vbi_jax.vehicle import VehicleParameters, steady_state, with_profile_contact
from vbi_jax.track import Track

#: the tables' shift step in these tests, m (module docstring)
COARSE_STEP = 2.0e-4


@pytest.fixture(autouse=True)
def coarse_tables(monkeypatch):
    """`ContactCase.vehicle` builds its tables on the coarse grid and counts the builds (a fresh cache)."""
    builds = []

    def build(params, wheel, rail, geometry):
        builds.append(
            (Path(wheel.name).name.split()[0], Path(rail.name).name.split()[0], float(geometry.rail_inclination))
        )
        return with_profile_contact(params, wheel, rail, geometry, shift_step=COARSE_STEP)

    monkeypatch.setattr(_contact, "with_profile_contact", build)
    monkeypatch.setattr(_contact, "_BUILT", {})
    return builds


def _write(folder: Path, name: str, text: str) -> Path:
    p = folder / name
    p.write_text(textwrap.dedent(text))
    return p


def _wheel_file(folder: Path) -> Path:
    """S1002's points as a two-column file in mm (`y_mm,z_mm`), nine decimals."""
    w = s1002_wheel()
    rows = "\n".join(f"{y * 1e3:.9f},{z * 1e3:.9f}" for y, z in zip(w.lateral, w.vertical))
    return _write(folder, "wheel.csv", "y_mm,z_mm\n" + rows + "\n")


def test_the_contact_model_names_agree():
    """The verbs' choices (JAX-free), the schema's and `ContactParameters`' are the same models; the vehicle
    file's numbers are `ContactParameters`' fields."""
    assert CONTACT_CHOICES == CONTACT_MODEL_NAMES == CONTACT_MODELS
    fields = set(ContactParameters.__dataclass_fields__) - {"model", "profile"}
    assert set(CONTACT_PARAMETER_NAMES) == fields


def test_a_vehicle_files_contact_table(tmp_path):
    """Numbers to `ContactParameters`, the model, a two-column wheel file relative to the vehicle file, "1:20",
    gauge and back-to-back; the file's points read back to 1e-12 m; the set layout reads the same."""
    _wheel_file(tmp_path)
    text = """
        car_mass = 41000.0
        [contact]
        mu = 0.25
        model = "profile"
        wheel_profile = "wheel.csv"
        rail_profile = "UIC60"
        rail_inclination = "1:20"
        track_gauge = 1.437
        back_to_back = 1.358
        """
    vehicle, contact = read_vehicle_file(_write(tmp_path, "vehicle.toml", text))
    assert float(vehicle.car_mass) == 41000.0 and float(vehicle.contact.mu) == 0.25
    assert vehicle.contact.model == "knife-edge" and vehicle.contact.profile is None  # nothing built
    assert contact.model == "profile" and contact.source == str(tmp_path / "vehicle.toml")
    assert contact.wheel_profile == str((tmp_path / "wheel.csv").resolve()) and contact.rail_profile == "60E1"
    assert contact.rail_inclination == pytest.approx(0.05, abs=1e-15)
    assert (contact.track_gauge, contact.back_to_back) == (1.437, 1.358)
    assert (contact.gauge_measuring_depth, contact.flange_back_offset) == (0.014, 0.070)  # the defaults
    g = contact.geometry()
    assert (float(g.track_gauge), float(g.back_to_back), float(g.rail_inclination)) == (1.437, 1.358, 0.05)
    w, s = contact.wheel(), s1002_wheel()
    np.testing.assert_allclose(w.lateral, s.lateral, atol=1e-12, rtol=0)
    np.testing.assert_allclose(w.vertical, s.vertical, atol=1e-12, rtol=0)
    sets = '[my_train]\ncar_mass = 41000.0\n[my_train.contact]\nmodel = "profile"\nrail_inclination = 0.05\n'
    vehicle2, contact2 = read_vehicle_file(_write(tmp_path, "sets.toml", sets))
    assert vehicle2.name == "my_train" and float(vehicle2.car_mass) == 41000.0
    assert contact2.model == "profile" and contact2.rail_inclination == 0.05
    assert contact2.wheel_profile == "S1002"
    beside = '[my_train]\ncar_mass = 41000.0\n[contact]\nmodel = "profile"\n'
    with pytest.raises(VbiInputError, match=r"sets\.toml: contact: .*write it as \[my_train\.contact\]"):
        read_vehicle_file(_write(tmp_path, "sets.toml", beside))


def test_the_benchmarks_simpack_profiles(tmp_path):
    """SIMPACK .prw / .prr files by absolute path (read from ../shared/contact, not copied); a rail file
    given as the wheel is refused, naming the key and the kind."""
    folder = contact_dir() / "profiles"
    wheel, rail = folder / "MBench_S1002_v3.prw", folder / "MBench_UIC60_v3.prr"
    text = f'[contact]\nmodel = "profile"\nwheel_profile = "{wheel}"\nrail_profile = "{rail}"\nrail_inclination = 0\n'
    _, contact = read_vehicle_file(_write(tmp_path, "v.toml", text))
    assert contact.wheel().kind == "wheel" and contact.rail().kind == "rail"
    record = contact.description()
    assert record["wheel_profile"]["name"] is None and record["wheel_profile"]["file"] == str(wheel)
    assert record["wheel_profile"]["sha256"] == hashlib.sha256(wheel.read_bytes()).hexdigest()
    assert record["rail_inclination_ratio"] == "upright"
    swapped = text.replace(f'wheel_profile = "{wheel}"', f'wheel_profile = "{rail}"')
    with pytest.raises(VbiInputError, match=r"v\.toml: contact\.wheel_profile: .*is a rail profile, expected a wheel"):
        read_vehicle_file(_write(tmp_path, "v.toml", swapped))


@pytest.mark.parametrize(
    "table, field, message",
    [
        ('modl = "profile"', "contact.modl", r"unknown key 'modl' in \[contact\].*did you mean 'model'\?"),
        ('model = "profil"', "contact.model", r"expected one of \['knife-edge', 'profile'\], got 'profil'; did you"),
        ('wheel_profile = "missing.csv"', "contact.wheel_profile", r"wheel profile file not found: .*missing\.csv"),
        ('rail_profile = "S1002"', "contact.rail_profile", r"rail profile file not found: .*S1002.*60E1"),
        ("rail_inclination = 40", "contact.rail_inclination", r'got 40; for 1:40 write "1:40" or 0\.025'),
        ('rail_inclination = "1/40"', "contact.rail_inclination", r"or \"1:n\" with n >= 10"),
        ("rail_inclination = 0.2", "contact.rail_inclination", r"slope in \[0, 0\.1\]"),
        ("back_to_back = 1.5", "contact.back_to_back", r"below the track gauge 1\.435"),
        ("track_gauge = 3.0", "contact.track_gauge", r"expected a finite value \[0\.6, 2\] m, got 3\.0"),
        ('profile_units = "cm"', "contact.profile_units", r"expected one of \['mm', 'm'\], got 'cm'"),
        ('mu = "dry"', "contact.mu", r"expected a number"),
    ],
)
def test_a_contact_table_is_refused_naming_the_file_and_the_key(tmp_path, table, field, message):
    path = _write(tmp_path, "vehicle.toml", f"[contact]\n{table}\n")
    with pytest.raises(VbiInputError, match=message) as err:
        read_vehicle_file(path)
    assert err.value.source == str(path) and err.value.field == field


def test_an_unreadable_profile_file_names_its_line(tmp_path):
    _write(tmp_path, "wheel.csv", "y_mm,z_mm\n0.0,0.0\n1.0,oops\n")
    path = _write(tmp_path, "vehicle.toml", '[contact]\nwheel_profile = "wheel.csv"\n')
    with pytest.raises(VbiInputError, match=r"vehicle\.toml: contact\.wheel_profile: .*wheel\.csv, line 3"):
        read_vehicle_file(path)


def test_model_contact_overrides_the_vehicle_file_and_nothing_is_built(tmp_path, coarse_tables):
    """`[model] contact` over the vehicle file's model (its profiles kept); `--contact` over it in a verb's
    case; an unknown model refused naming `model.contact` / `--contact`; reading a configuration builds no
    table."""
    _write(tmp_path, "vehicle.toml", '[contact]\nmodel = "profile"\nrail_inclination = "1:20"\n')
    grid = '[model]\nvehicle = "vehicle.toml"\n{}\n[scenarios.grid]\npga_g = [0.1]\n'
    cfg = load_config(_write(tmp_path, "c.toml", grid.format("")))
    case = model_case(cfg.model, cfg.base_dir, source=cfg.source)
    assert case.contact_model == "profile" and case.contact.rail_inclination == 0.05
    cfg = load_config(_write(tmp_path, "c.toml", grid.format('contact = "knife-edge"')))
    case = model_case(cfg.model, cfg.base_dir, source=cfg.source)
    assert case.contact_model == "knife-edge" and case.contact.rail_inclination == 0.05
    assert case.vehicle_parameters().contact.model == "knife-edge"
    with pytest.raises(VbiInputError, match=r"c\.toml: model\.contact: expected one of .*did you mean 'profile'"):
        load_config(_write(tmp_path, "c.toml", grid.format('contact = "profiles"')))
    case = case_from_files(vehicle=tmp_path / "vehicle.toml", contact="knife-edge")
    assert case.contact_model == "knife-edge" and case.contact.source == str(tmp_path / "vehicle.toml")
    assert case_from_files(contact="profile").contact == ContactCase(model="profile")
    assert case_from_files().with_contact("profile").contact == ContactCase(model="profile")
    with pytest.raises(VbiInputError, match="--contact: unknown contact model 'wheel'"):
        case_from_files(contact="wheel")
    assert case_from_files().vehicle_parameters() is None  # the knife-edge default: the vehicle as given
    assert coarse_tables == []


def test_the_tables_are_built_once_per_case_and_pickle(tmp_path, coarse_tables):
    """Two cases of the same inputs share one build; another inclination builds again; the built vehicle
    pickles (the campaign's set-up goes to its workers pickled) with its tables equal and runs steady
    curving to the same wheel forces; `load_vehicle` (the Python API) gives a profile file's vehicle with its
    tables."""
    first = case_from_files(contact="profile").vehicle_parameters()
    again = model_case(ModelConfig(contact="profile")).vehicle_parameters()
    assert again is first and len(coarse_tables) == 1
    assert coarse_tables[0] == ("S1002", "60E1", 0.025)
    steep = ContactCase(model="profile", rail_inclination=0.05).vehicle(VehicleParameters())
    assert len(coarse_tables) == 2 and steep is not first
    assert first.contact.model == "profile"
    copy = pickle.loads(pickle.dumps(first))
    for name in ("pose", "tread", "flange"):
        np.testing.assert_array_equal(getattr(copy.contact.profile, name), getattr(first.contact.profile, name))
    track = Track.curve(750.0, 0.105)
    a = steady_state(first, track, 120.0 / 3.6)[1]
    b = steady_state(copy, track, 120.0 / 3.6)[1]
    np.testing.assert_allclose(np.asarray(b.wheel_load), np.asarray(a.wheel_load), rtol=1e-12)
    assert float(np.min(a.wheel_load)) > 30e3  # a loaded curving wheelset, not an empty result
    loaded = load_vehicle(_write(tmp_path, "v.toml", '[contact]\nmodel = "profile"\nrail_inclination = "1:20"\n'))
    assert loaded.contact.model == "profile" and loaded.contact.profile is not None
    assert coarse_tables[-1] == ("S1002", "60E1", 0.05)


def test_model_json_records_the_contact(tmp_path):
    """The profile case's record: the model, each profile with its file and digests, the inclination and
    geometry; a campaign resumed with a changed profile file is refused naming the contact; a record written
    without a contact entry (the knife-edge model) is the knife-edge case's."""
    wheel = _wheel_file(tmp_path)
    _write(tmp_path, "vehicle.toml", '[contact]\nmodel = "profile"\nwheel_profile = "wheel.csv"\n')
    cfg = load_config(
        _write(tmp_path, "c.toml", '[model]\nvehicle = "vehicle.toml"\n[scenarios.grid]\npga_g = [0.1]\n')
    )
    case = model_case(cfg.model, cfg.base_dir, source=cfg.source)
    record = json.loads(json.dumps(case_record(case, cfg.model, None, modes=False)))
    contact = record["contact"]
    assert contact["model"] == "profile" and contact["rail_inclination_ratio"] == "1:40"
    assert contact["wheel_profile"]["file"] == str(wheel.resolve()) and contact["wheel_profile"]["name"] is None
    assert contact["wheel_profile"]["sha256"] == hashlib.sha256(wheel.read_bytes()).hexdigest()
    assert contact["rail_profile"] == {**contact["rail_profile"], "name": "60E1", "file": None, "sha256": None}
    assert contact["wheel_profile"]["points_sha256"] != contact["rail_profile"]["points_sha256"]
    assert (contact["track_gauge_m"], contact["back_to_back_m"], contact["gauge_measuring_depth_m"]) == (
        1.435,
        1.36,
        0.014,
    )
    assert "model" not in record["vehicle"]["parameters"]["contact"]
    out = tmp_path / "out"
    out.mkdir()
    (out / MODEL_RECORD).write_text(json.dumps(record))
    assert write_case_record(out, cfg) == out / MODEL_RECORD  # the same case: kept, nothing built
    (tmp_path / "moved").mkdir()  # the same files elsewhere: the same case
    (tmp_path / "moved" / "w.csv").write_bytes(wheel.read_bytes())
    _write(tmp_path / "moved", "vehicle.toml", '[contact]\nmodel = "profile"\nwheel_profile = "w.csv"\n')
    moved = load_config(_write(tmp_path / "moved", "c.toml", (tmp_path / "c.toml").read_text()))
    assert write_case_record(out, moved) == out / MODEL_RECORD
    wheel.write_text(wheel.read_text().replace("y_mm,z_mm", "# the same points\ny_mm,z_mm"))
    with pytest.raises(VbiInputError, match="the case differs in 'contact'"):
        write_case_record(out, cfg)
    # a knife-edge record without a contact entry, its model beside the vehicle's contact numbers
    knife = load_config(_write(tmp_path, "k.toml", "[scenarios.grid]\npga_g = [0.1]\n"))
    old = json.loads(json.dumps(case_record(model_case(knife.model), knife.model, None, modes=False)))
    assert old.pop("contact") == {"model": "knife-edge"}
    old["vehicle"]["parameters"]["contact"].update({"model": "knife-edge", "profile": None})
    (out / MODEL_RECORD).write_text(json.dumps(old))
    assert write_case_record(out, knife) == out / MODEL_RECORD


def _recording(monkeypatch, name: str, calls: list):
    """The study `name` replaced by one that records its keyword arguments (the verb reads its signature)."""
    fn = studies.STUDIES[name]

    @functools.wraps(fn)
    def record(**kw):
        calls.append(kw)
        return {"recorded": name}

    monkeypatch.setitem(studies.STUDIES, name, record)


def test_the_study_verb_passes_the_contact_on(tmp_path, monkeypatch, capsys):
    """embankment takes --vehicle FILE (its [contact]) and --contact over it; no-earthquake and
    coupled-seismic get it in their case, the campaign studies as a model name; the studies without a train
    model option refuse it, before any compute."""
    calls = []
    for name in ("embankment", "no-earthquake", "coupled-seismic", "timing", "record-suite", "arrival-positions"):
        _recording(monkeypatch, name, calls)
    vehicle = _write(tmp_path, "v.toml", '[contact]\nmu = 0.25\nmodel = "profile"\nrail_inclination = "1:20"\n')
    assert main(["study", "embankment", "--vehicle", str(vehicle), "--contact", "knife-edge", "--json"]) == 0
    kw = calls.pop()
    assert float(kw["vehicle"].contact.mu) == 0.25
    assert kw["contact"].model == "knife-edge" and kw["contact"].rail_inclination == 0.05
    assert main(["study", "embankment", "--vehicle", str(vehicle)]) == 0
    assert calls.pop()["contact"].model == "profile"
    assert main(["study", "embankment", "--contact", "profile"]) == 0
    assert calls.pop()["contact"] == "profile"
    for name in ("no-earthquake", "coupled-seismic"):
        assert main(["study", name, "--contact", "profile", "--stiffness", "uncracked"]) == 0
        case = calls.pop()["case"]
        assert case.contact == ContactCase(model="profile") and case.bridge.spec.stiffness == "uncracked"
        assert main(["study", name, "--vehicle", str(vehicle)]) == 0
        assert calls.pop()["case"].contact.rail_inclination == 0.05
    for name in ("timing", "record-suite", "arrival-positions"):
        assert main(["study", name, "--contact", "profile"]) == 0
        assert calls.pop()["contact"] == "profile"
    capsys.readouterr()
    for argv, what in (
        (["study", "paths", "--contact", "profile"], "--contact does not apply"),
        (["study", "sensitivity", "--contact", "profile"], "--contact does not apply"),
        (["study", "bridge-seismic", "--contact", "profile"], "--contact does not apply"),
        (["study", "embankment", "--bridge", str(vehicle)], "--bridge does not apply"),
        (["study", "timing", "--vehicle", str(vehicle)], "--bridge and --vehicle do not apply"),
        (["study", "bridge-seismic", "--vehicle", str(vehicle)], "--vehicle does not apply to this study (no train)"),
    ):
        assert main(argv) == 2, argv
        assert what in capsys.readouterr().err
    assert calls == []
    assert main(["study", "embankment", "--vehicle", str(tmp_path / "none.toml")]) == 2
    assert "none.toml" in capsys.readouterr().err


class _Vehicle(Exception):
    """Raised by the embankment's first computation in its place, with the vehicle it was given."""


def test_the_embankment_study_runs_a_vehicle_files_profiles(tmp_path, monkeypatch, coarse_tables):
    """`embankment_study` with a vehicle file's profile contact (a two-column S1002 at 1:20) hands its runs
    the file's vehicle with the tables of those profiles; an unknown model is refused by name. (The run
    itself, some 2.5 minutes on 2 cores at 0.2 s, is `vbi-jax study embankment --contact profile`'s; here the
    summary's first computation stops it.)"""

    def summary(**kw):
        raise _Vehicle(kw["vehicle"])

    monkeypatch.setattr(embankment, "embankment_summary", summary)
    _wheel_file(tmp_path)
    text = '[contact]\nmu = 0.25\nmodel = "profile"\nwheel_profile = "wheel.csv"\nrail_inclination = "1:20"\n'
    vehicle, contact = read_vehicle_file(_write(tmp_path, "v.toml", text))
    with pytest.raises(_Vehicle) as run:
        studies.embankment_study(tmp_path / "emb", vehicle=vehicle, contact=contact, plot=False)
    given = run.value.args[0]
    assert coarse_tables == [("wheel.csv", "60E1", 0.05)]
    assert given.contact.model == "profile" and float(given.contact.mu) == 0.25
    assert given.contact.profile.shift_step == pytest.approx(COARSE_STEP, rel=1e-12)
    with pytest.raises(VbiInputError, match=r"embankment: contact: unknown contact model 'profiles'.*'profile'"):
        studies.embankment_study(tmp_path / "emb", contact="profiles")


class _System(Exception):
    """Raised in place of building a coupled system: its vehicle's contact model."""


def test_the_coupled_verbs_take_the_profile_model_to_the_coupled_system(tmp_path, monkeypatch):
    """demo (after its steady-curving check with the profile tables) and sensitivity build their case's
    system with the profile model (stopped there: `build_coupled_system` is given its vehicle)."""
    import vbi_jax.scenario._case as case_module

    def build(*args, vehicle=None, **kw):  # no vehicle: the default one, the knife edge
        raise _System("knife-edge" if vehicle is None else vehicle.contact.model)

    monkeypatch.setattr(case_module, "build_coupled_system", build)
    with pytest.raises(_System, match="profile"):
        main(["demo", "--contact", "profile", "--vehicles", "1", "--out", str(tmp_path / "demo"), "--no-progress"])
    sens = _write(tmp_path, "sens.toml", EXAMPLE_SENSITIVITY_CONFIG)
    with pytest.raises(_System, match="profile"):
        main(["sensitivity", str(sens), "--contact", "profile"])
    with pytest.raises(_System, match="knife-edge"):
        main(["sensitivity", str(sens)])


def test_a_campaign_runs_the_profile_model(tmp_path):
    """`[model] contact = "profile"` through a whole (tiny) campaign: the row runs to a result within the
    limits (Q/P well below 0.8 at 0.1 g) and the case's record names the profile model."""
    import pandas as pd

    from helpers import tiny_campaign_toml

    text = tiny_campaign_toml("profile", batch=1, mode="sequential").replace(
        "[model]\n", '[model]\ncontact = "profile"\n'
    )
    cfg = _write(tmp_path, "campaign.toml", text)
    pd.DataFrame(
        {"scenario_id": [0], "record": "synthetic", "seed": [3], "pga_g": [0.1], "arrival_time_s": [0.1]}
    ).to_csv(tmp_path / "scenarios.csv", index=False)
    out = tmp_path / "out"
    assert main(["campaign", str(cfg), "--workers", "1", "--out", str(out), "--no-progress"]) == 0
    df = pd.read_parquet(out / "results")
    assert (df["status"] == 0).all(), df["status_text"].tolist()
    record = json.loads((out / MODEL_RECORD).read_text())
    assert record["contact"]["model"] == "profile"
    assert 0.0 < float(df["derailment_v1"].iloc[0]) < 0.8


def test_the_bench_case_carries_the_contact_model(tmp_path, monkeypatch):
    """`vbi-jax bench --contact profile`: the model reaches the bench's case (its environment, for the worker
    processes too) and its campaign's `[model]`, and the result names it."""
    monkeypatch.setenv(CASE_ENVIRONMENT["contact"], "")  # restored (unset) after the test

    def run_bench(**kw):
        return {"case_seen": case_files(), "campaign_model": paper_campaign_tables()["model"]}

    monkeypatch.setattr(bench, "run_bench", run_bench)
    out = tmp_path / "bench.json"
    assert main(["bench", "--contact", "profile", "--json", "--out", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["case_seen"] == {"contact": "profile"} and res["campaign_model"]["contact"] == "profile"
    assert res["contact_model"] == "profile" and "profile contact (S1002 on 60E1 at 1:40)" in res["case"]
