"""The record-suite study's records: the paper's Table I as the shared folder holds it, each record at its
recorded amplitude, checked against the PGAs Table I lists."""

from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import records_dir
from vbi_jax import GRAVITY
from vbi_jax.scenario import ScenarioSetup, scenario_motion
from vbi_jax.studies import TABLE_I_RECORDS
from vbi_jax.studies._suite import _suite_names

#: Table I's (X, Y, Z) PGAs (g, two decimals) of the records whose event and station the folder holds
TABLE_I_PGA_G = {
    9: (0.15, 0.09, 0.03),
    10: (0.06, 0.07, 0.04),
    14: (0.09, 0.10, 0.03),
    15: (0.26, 0.22, 0.18),
    18: (0.10, 0.07, 0.03),
}


def test_table_i_suite_at_recorded_amplitude():
    folder, names = _suite_names(records_dir(), "table-1")
    wanted = {n for _, folders in TABLE_I_RECORDS.values() for n in folders}
    assert set(names) <= wanted and len(names) >= len(TABLE_I_PGA_G)
    setup = ScenarioSetup(system=None, records={n: folder / n for n in names}, duration_s=30.0, ground_dt=0.005)
    for number, pga in TABLE_I_PGA_G.items():
        (name,) = TABLE_I_RECORDS[number][1]
        row = {"record": name, "pga_g": math.nan, "scale": 1.0, "arrival_time_s": 0.0}
        m = scenario_motion(row, setup)
        peak = np.max(np.abs(np.asarray(m.acc)), axis=1) / GRAVITY
        # the horizontals to the table's two decimals and the resampling to 5 ms (the vertical's peak can
        # come with the P waves, before the record's start at 5 % of the horizontals' Arias intensity)
        np.testing.assert_allclose(peak[:2], pga[:2], atol=0.006, err_msg=f"Table I no. {number} ({name})")
        assert peak[2] <= pga[2] + 0.006


def test_suite_names_all_and_refusal():
    folder, every = _suite_names(records_dir(), "all")
    _, table_i = _suite_names(folder, "table-1")
    assert set(table_i) < set(every)
    with pytest.raises(Exception, match="table-1"):
        _suite_names(folder, "paper")
