"""Growing a campaign: rerun into the same `--out` with a larger `[scenarios] n` of a sample whose first n rows
do not change when n grows (Monte Carlo), and only the new scenarios run.

A Monte Carlo sample draws its uniforms row by row from one seeded stream (`sample_scenarios`), so the sample of
32 begins with the sample of 24, exactly; this is checked on the rows themselves, not assumed. A Latin
hypercube's strata depend on n, so it does not nest: refused, saying so. Everything else that differs (n
shrinking, another seed, another distribution, another batch) stays "a different campaign" (`CampaignStore`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .._errors import VbiInputError
from ._store import CampaignStore, _normalise


def _without_n(cfg: dict) -> dict:
    sc = {k: v for k, v in cfg.get("scenarios", {}).items() if k != "n"}
    return {**cfg, "scenarios": sc}


def _slowest_kmh(table: pd.DataFrame) -> float:
    """The slowest valid speed, as `prepare` picks it (it fixes the campaign's step and step count)."""
    v = pd.to_numeric(table["speed_kmh"], errors="coerce").to_numpy(dtype=float)
    v = v[np.isfinite(v) & (v > 0)]
    return float(v.min()) if v.size else float("nan")


def _in_stored_order(store: CampaignStore, scenarios: pd.DataFrame) -> pd.DataFrame:
    """A grown campaign's scenarios in the order it stores them (its rows first, then the added rows, each
    as they were run): a rerun that orders the whole table anew must still resume it. When the ids differ,
    `scenarios` as it is (`initialise` then refuses it)."""
    ids = store.scenarios["scenario_id"]
    if len(ids) != len(scenarios) or set(ids.tolist()) != set(scenarios["scenario_id"].tolist()):
        return scenarios
    return scenarios.set_index("scenario_id").loc[ids].reset_index()[list(scenarios.columns)]


def grow_campaign(store: CampaignStore, config: dict, scenarios: pd.DataFrame, chunk_size: int) -> pd.DataFrame:
    """The scenario table to `store.initialise` the campaign `config` with.

    When the store holds a campaign whose configuration differs from `config` only in a larger
    `scenarios.n` of a Monte Carlo sample, with the same `chunk_size`, and the stored scenarios are the
    first rows of `scenarios` unchanged (same `scenario_id`, bit-identical values), the new rows are
    appended to the store (`CampaignStore.extend`, in the order given) and the grown table is returned:
    the finished chunks are kept, only the new ones are pending. A Latin hypercube, or new rows with a
    slower train than every stored one (the step and step count of the campaign would change), raise
    `VbiInputError` saying why. A rerun of a grown campaign gets `scenarios` in the stored order. In every
    other case `scenarios` is returned as it is, and `initialise` resumes the campaign or refuses it as a
    different one."""
    if not store.config_path.is_file():
        return scenarios
    meta = store._read_meta()
    old, new = meta.get("config", {}), _normalise(config)
    if old == new and meta.get("segments"):
        return _in_stored_order(store, scenarios)
    if old == new or meta.get("chunk_size") != chunk_size:
        return scenarios
    sc_old, sc_new = old.get("scenarios", {}), new.get("scenarios", {})
    if "distributions" not in sc_new or _without_n(old) != _without_n(new):
        return scenarios
    n_old, n_new = int(sc_old.get("n", 10)), int(sc_new.get("n", 10))  # 10: `campaign_scenarios`' default
    if n_new <= n_old:
        return scenarios
    where = str(store.directory)
    if sc_new.get("method", "monte-carlo") == "latin-hypercube":
        raise VbiInputError(
            f"a Latin hypercube of {n_new} does not contain the one of {n_old} (its strata "
            f"depend on n), so the {n_old} finished scenarios cannot be kept: use a new --out, or "
            f'keep n = {n_old}, or sample with method = "monte-carlo", whose samples nest',
            source=where,
            field="scenarios.n",
        )
    stored = store.scenarios
    ids = set(stored["scenario_id"].tolist())
    kept = scenarios[scenarios["scenario_id"].isin(ids)]
    if len(kept) != len(stored):
        return scenarios
    # the stored rows, looked up in the new table by id: they must be the same rows, bit for bit
    kept = kept.set_index("scenario_id").loc[stored["scenario_id"]].reset_index()[list(scenarios.columns)]
    if list(kept.columns) != list(stored.columns) or not store._roundtrip(kept).equals(stored):
        return scenarios
    added = scenarios[~scenarios["scenario_id"].isin(ids)]
    v_old, v_new = _slowest_kmh(stored), _slowest_kmh(scenarios)
    if not (v_old == v_new or (np.isnan(v_old) and np.isnan(v_new))):
        raise VbiInputError(
            f"the {len(added)} new scenarios include a slower train ({v_new:g} km/h) than the "
            f"{len(stored)} stored ones (slowest {v_old:g} km/h), which changes the campaign's "
            f"time step and step count: use a new --out, or keep n = {n_old}",
            source=where,
            field="scenarios.n",
        )
    return store.extend(config, added.reset_index(drop=True))
