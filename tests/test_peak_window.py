"""Each vehicle's peaks over its passage of the deck (`PeakWindow`): the windows against the passage time, a rough
patch of track on the embankment after the deck that changes the whole-run peaks and leaves the deck-window
peaks as they are, the vehicles of a train crossing one deck with peaks close to each other, and the
`Status.BEFORE_EARTHQUAKE` bit of a limit exceeded on the deck before the earthquake arrives (sequential and
shared-schedule runs alike)."""

from __future__ import annotations

import equinox as eqx
import jax
import numpy as np
import pytest

import vbi_jax  # noqa: F401  (float64)
from vbi_jax import Status, VbiInputError
from vbi_jax.coupled import PeakWindow, deck_passage, simulate, simulate_shared, vehicle_windows
from vbi_jax.track import TabulatedIrregularity, sample_irregularity, tabulate_irregularity
from helpers import small_bridge_motion, small_bridge_system, tiny_campaign_toml

N_VEHICLES = 3


@pytest.fixture(scope="module")
def system():
    return small_bridge_system(n_vehicles=N_VEHICLES, n_modes=6, approach_length=60.0)


def axle_span(system) -> float:
    p = system.train.vehicle
    return 2.0 * float(p.half_bogie_spacing + p.half_wheelbase)


def with_rough_patch(system, start: float, length: float, scale: float):
    """`system` with a rough patch of track added to its irregularity: a sample `scale` times the low German
    spectrum, faded in over 1 m from `start` (m of track) and out again over 1 m from `start + length`."""
    tab = system.track.irregularity
    assert isinstance(tab, TabulatedIrregularity)
    n, ds, s0 = tab.coefficients.shape[0], float(tab.ds), float(tab.s0)
    irr = sample_irregularity(7, scale=scale, half_gauge=float(system.track.half_gauge))

    def faded_in(at):
        t = tabulate_irregularity(irr, s0, s0 + (n - 0.5) * ds, ds, taper_start=at, taper_length=1.0)
        assert t.coefficients.shape == tab.coefficients.shape
        return t.coefficients

    patch = faded_in(start) - faded_in(start + length)
    return eqx.tree_at(lambda s: s.track.irregularity.coefficients, system, tab.coefficients + patch)


def per_vehicle(res):
    """Per vehicle: the largest derailment factor, offload factor and EN 14363 Y/Q of its wheels."""
    pk = res.peaks
    return np.stack(
        [
            np.asarray(pk.derailment).max(-1),
            np.asarray(pk.offload).max(-1),
            np.asarray(pk.car_acc_lateral),
            np.asarray(res.en14363.yq).max(-1),
        ]
    )


def test_the_windows_span_each_vehicle_on_the_deck(system):
    t_in, t_out = (np.asarray(x) for x in deck_passage(system))
    v = float(system.train.speed)
    np.testing.assert_allclose(t_in, np.arange(N_VEHICLES) * float(system.train.spacing) / v, rtol=1e-12)
    np.testing.assert_allclose(t_out[-1], float(system.passage_time()), rtol=1e-12)
    np.testing.assert_allclose(t_out - t_in, (float(system.track_deck_length) + axle_span(system)) / v, rtol=1e-12)
    begin, end = (np.asarray(x) for x in vehicle_windows(system, PeakWindow.deck(12.0), 1.5))
    np.testing.assert_allclose(begin, t_in - 12.0 / v, rtol=1e-12)
    np.testing.assert_allclose(end, np.minimum(t_out, 1.5), rtol=1e-12)
    begin, end = (np.asarray(x) for x in vehicle_windows(system, PeakWindow.whole_run(), 9.0))
    assert np.all(begin == 0.0) and np.all(end == 9.0)
    for bad in (dict(kind="all"), dict(settling_distance=-1.0), dict(settling_distance=float("inf"))):
        with pytest.raises(VbiInputError):
            PeakWindow(**bad)


def test_a_rough_patch_after_the_deck_changes_only_the_whole_run_peaks(system):
    # the patch starts 2 m past where the first vehicle's front axle is when its last axle leaves the deck:
    # every vehicle meets it only after its window, the first one (and the second) before the run ends
    start = float(system.track_deck_length) + axle_span(system) + 2.0
    rough = with_rough_patch(system, start, 6.0, scale=1.5)
    deck, deck_rough = (per_vehicle(simulate(s, None)) for s in (system, rough))
    run, run_rough = (per_vehicle(simulate(s, None, peak_window="run")) for s in (system, rough))
    np.testing.assert_allclose(deck_rough, deck, rtol=1e-9)
    # the whole run counts the first vehicle's run over the patch: its derailment factor rises
    assert run_rough[0, 0] > 1.2 * run[0, 0], (run_rough[0], run[0])
    assert np.all(run >= deck - 1e-12)


def test_the_vehicles_peaks_on_the_deck_are_close(system):
    deck = per_vehicle(simulate(system, None))[0]
    assert (deck.max() - deck.min()) / deck.max() < 0.10, deck


def test_a_limit_exceeded_before_the_earthquake_has_its_own_status(system):
    # a rough patch on the deck that drives the wheels past the derailment limit (with no loss of contact)
    rough = with_rough_patch(system, 20.0, 6.0, scale=3.5)
    quiet = simulate(rough, None, en14363_evaluation=None)
    assert np.asarray(quiet.peaks.derailment).max() > 0.8
    assert np.asarray(quiet.peaks.min_wheel_load).min() > 0.0 and not int(quiet.status) & Status.CONTACT_LOSS
    assert int(quiet.status) & Status.BEFORE_EARTHQUAKE
    motion = small_bridge_motion(seed=2, duration=4.0, pga_horizontal=0.01).without_metadata()
    t0, t_end = float(system.start_time()), float(system.passage_time())
    early, late = motion.with_arrival(t0), motion.with_arrival(t_end + 1.0)
    for m, before in ((early, False), (late, True)):
        res = simulate(rough, m, en14363_evaluation=None)
        assert bool(int(res.status) & Status.BEFORE_EARTHQUAKE) == before
    motions = jax.tree_util.tree_map(lambda *x: np.stack(x), early, late)
    shared, _ = simulate_shared(rough, motions)
    bits = np.asarray(shared.status) & int(Status.BEFORE_EARTHQUAKE)
    assert bits.tolist() == [0, int(Status.BEFORE_EARTHQUAKE)]
    # without the patch nothing is exceeded: no such status
    assert not int(simulate(system, None, en14363_evaluation=None).status) & Status.BEFORE_EARTHQUAKE


def test_the_campaign_takes_the_window_from_its_configuration(tmp_path):
    import pandas as pd

    from vbi_jax.campaign import load_config, prepare

    pd.DataFrame({"scenario_id": [0], "record": ["synthetic"], "speed_kmh": [120.0]}).to_csv(
        tmp_path / "scenarios.csv", index=False
    )
    path = tmp_path / "campaign.toml"
    for lines, want in (
        ("", PeakWindow()),
        ('peak_window = "run"', PeakWindow.whole_run()),
        ("settling_distance = 15.0", PeakWindow.deck(15.0)),
    ):
        path.write_text(tiny_campaign_toml() + lines + "\n")
        assert prepare(load_config(path), pd.read_csv(tmp_path / "scenarios.csv")).peak_window == want
    for bad in ('peak_window = "all"', "settling_distance = -1.0"):
        path.write_text(tiny_campaign_toml() + bad + "\n")
        with pytest.raises(VbiInputError):
            load_config(path)
