"""Scenario tables: one row per train-bridge-earthquake analysis (a campaign's rows, the sensitivity verb's
one row), built as grids, samples or from files, and checked before any compute.

Standard columns (SI units except where the name says otherwise):

| column | type | meaning |
|---|---|---|
| `scenario_id` | int | stable identifier, 0..N-1 in table order when assigned here; the key of the results |
| `record` | str | a record name from the record suite, or `"synthetic"` for the synthetic generator |
| `seed` | int | seed of the synthetic ground motion (>= 0; unused for a recorded motion) |
| `pga_g` | float | target horizontal PGA in g (9.80665 m/s^2); NaN means "scale the record by `scale`" |
| `scale` | float | scale factor on the record (dimensionless, >= 0), used when `pga_g` is NaN |
| `incidence_deg` | float | incidence angle of the horizontal components on the bridge axes, degrees |
| `arrival_time_s` | float | earthquake arrival time relative to the train's first axle entering the deck, s (< 0:
shaking first) |
| `speed_kmh` | float | train speed, km/h (> 0) |
| `irregularity_seed` | int | seed of the track irregularity sample (>= 0) |

Any other column (a model parameter to sample, e.g. `bridge_damping`) is kept as it is, after the standard
columns. Column names that are not standard are never an error: a misspelled standard column becomes an extra
column and the standard one takes its default, so check `SCENARIO_COLUMNS` when in doubt.
"""

from __future__ import annotations

import difflib
import itertools
import math
import os
from collections.abc import Collection, Mapping
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats
from scipy.stats import qmc

from .._errors import VbiInputError, check_positive_int
from ._schema import DEFAULT_SCENARIO, DISTRIBUTION_DOCS, MAX_PGA_G, MAX_SPEED_KMH, SYNTHETIC

#: The standard scenario columns, in table order.
SCENARIO_COLUMNS: tuple[str, ...] = (
    "scenario_id",
    "record",
    "seed",
    "pga_g",
    "scale",
    "incidence_deg",
    "arrival_time_s",
    "speed_kmh",
    "irregularity_seed",
)

# DEFAULT_SCENARIO (defaults of the standard columns) and SYNTHETIC (the synthetic motion's record name) are
# the configuration schema's (`_schema`), shared with the layer that builds a scenario's inputs from a row

_INT_COLUMNS = ("scenario_id", "seed", "irregularity_seed")
_FLOAT_COLUMNS = ("pga_g", "scale", "incidence_deg", "arrival_time_s", "speed_kmh")


def _complete(df: pd.DataFrame, source: str | None = None, defaults: Mapping | None = None) -> pd.DataFrame:
    """A copy of `df` with the missing standard columns at their defaults (`defaults` over `DEFAULT_SCENARIO`),
    `scenario_id` = 0..N-1 when absent, standard columns first and in their dtypes (int64, str, float64),
    extra columns after, index reset."""
    out = df.reset_index(drop=True).copy()
    if "scenario_id" not in out.columns:
        out["scenario_id"] = np.arange(len(out), dtype=np.int64)
    for col, default in {**DEFAULT_SCENARIO, **dict(defaults or {})}.items():
        if col not in out.columns:
            out[col] = default
    for col in _INT_COLUMNS:
        values = pd.to_numeric(out[col], errors="coerce").to_numpy(dtype=float)
        bad = ~np.isfinite(values) | (values != np.round(values))
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise VbiInputError(f"row {row}: expected an integer, got {out[col].iloc[row]!r}", source=source, field=col)
        out[col] = values.astype(np.int64)
    for col in _FLOAT_COLUMNS:
        values = pd.to_numeric(out[col], errors="coerce")
        bad = values.isna() & out[col].notna()
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            raise VbiInputError(f"row {row}: expected a number, got {out[col].iloc[row]!r}", source=source, field=col)
        out[col] = values.astype(np.float64)
    out["record"] = out["record"].astype(str)
    extras = [c for c in out.columns if c not in SCENARIO_COLUMNS]
    return out[list(SCENARIO_COLUMNS) + extras]


def scenario_table(rows=None, **columns) -> pd.DataFrame:
    """A complete scenario table from a DataFrame, a list of row dicts, or columns given as keywords.

    **Arguments:**

    - `rows`: a DataFrame or a list of {column: value} dicts; None: the table of `columns` alone.
    - `columns`: columns given as keywords, {column: values} (added to `rows` when both are given).

    **Returns:**

    The table with `DEFAULT_SCENARIO` for the missing standard columns and `scenario_id` 0..N-1 when absent,
    standard columns first in their dtypes, extra columns after.
    """
    if rows is None:
        frame = pd.DataFrame(columns)
    elif isinstance(rows, pd.DataFrame):
        frame = rows.assign(**columns) if columns else rows
    else:
        frame = pd.DataFrame(list(rows))
        if columns:
            frame = frame.assign(**columns)
    return _complete(frame)


def scenario_grid(**axes) -> pd.DataFrame:
    """Full factorial scenario table: the Cartesian product of the given value lists.

    Each keyword is a column (standard or extra) and its values, e.g.
    `scenario_grid(arrival_time_s=[-2, 0, 2], speed_kmh=[100, 200])` (6 rows); a scalar counts as a one-value
    list. The first keyword varies slowest, the last fastest (`itertools.product` order).

    **Arguments:**

    - `axes`: {column: values}, one list (or scalar) of values per column, in the columns' units.

    **Returns:**

    The table of every combination; columns not given take `DEFAULT_SCENARIO`, and `scenario_id` numbers the
    rows 0..N-1.
    """
    names, lists = [], []
    for name, values in axes.items():
        if name == "scenario_id":
            raise VbiInputError("scenario_id is assigned by the grid, not an axis", field="scenario_id")
        if isinstance(values, (str, bytes)) or not np.iterable(values):
            values = [values]
        values = list(values)
        if not values:
            raise VbiInputError("expected at least one value, got an empty list", field=name)
        names.append(name)
        lists.append(values)
    rows = list(itertools.product(*lists)) if names else [()]
    return _complete(pd.DataFrame(rows, columns=names))


# --------------------------------------------------------------------------------------------------------------
# sampling
# --------------------------------------------------------------------------------------------------------------

#: Distributions of `sample_scenarios` and their parameters (documented in `DISTRIBUTION_DOCS`).
DISTRIBUTIONS: dict[str, tuple[str, ...]] = {name: params for name, (params, _) in DISTRIBUTION_DOCS.items()}


def _param(spec: Mapping, name: str, column: str) -> float:
    try:
        v = float(spec[name])
    except KeyError:
        raise VbiInputError(
            f"{spec.get('dist')!r} needs the parameter {name!r}, got {dict(spec)!r}", field=column
        ) from None
    except (TypeError, ValueError):
        raise VbiInputError(f"parameter {name!r}: expected a number, got {spec[name]!r}", field=column) from None
    if not math.isfinite(v):
        raise VbiInputError(f"parameter {name!r}: expected a finite number, got {spec[name]!r}", field=column)
    return v


def _check_spec(column: str, spec) -> str:
    if not isinstance(spec, Mapping) or "dist" not in spec:
        raise VbiInputError(
            f"expected a dict with a 'dist' key (one of {sorted(DISTRIBUTIONS)}), got {spec!r}", field=column
        )
    dist = spec["dist"]
    if dist not in DISTRIBUTIONS:
        close = difflib.get_close_matches(str(dist), DISTRIBUTIONS, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise VbiInputError(
            f"unknown distribution {dist!r}{hint}; expected one of {sorted(DISTRIBUTIONS)}", field=column
        )
    unknown = set(spec) - {"dist", "p"} - set(DISTRIBUTIONS[dist])
    if unknown:
        raise VbiInputError(
            f"{dist!r} takes the parameters {list(DISTRIBUTIONS[dist])}, got also {sorted(unknown)}", field=column
        )
    return dist


def _inverse_cdf(column: str, spec: Mapping, u: np.ndarray):
    """Map uniforms `u` in (0, 1) to samples of the distribution `spec` (inverse-CDF transform)."""
    dist = _check_spec(column, spec)
    tiny = 1e-12
    if dist == "uniform" or dist == "loguniform" or dist == "integers":
        low, high = _param(spec, "low", column), _param(spec, "high", column)
        if not high > low:
            raise VbiInputError(f"expected high > low, got low={low!r}, high={high!r}", field=column)
        if dist == "uniform":
            return low + u * (high - low)
        if dist == "loguniform":
            if low <= 0:
                raise VbiInputError(f"loguniform needs low > 0, got {low!r}", field=column)
            return np.exp(np.log(low) + u * (np.log(high) - np.log(low)))
        if low != round(low) or high != round(high):
            raise VbiInputError(f"integers needs integer bounds, got low={low!r}, high={high!r}", field=column)
        # integers in [low, high), as numpy's Generator.integers
        k = np.floor(u * (high - low)).astype(np.int64)
        return (int(low) + np.clip(k, 0, int(high - low) - 1)).astype(np.int64)
    if dist == "normal":
        mean, std = _param(spec, "mean", column), _param(spec, "std", column)
        if std < 0:
            raise VbiInputError(f"expected std >= 0, got {std!r}", field=column)
        return mean + std * stats.norm.ppf(np.clip(u, tiny, 1 - tiny))
    if dist == "lognormal":
        median, beta = _param(spec, "median", column), _param(spec, "beta", column)
        if median <= 0 or beta < 0:
            raise VbiInputError(
                f"expected median > 0 and beta >= 0, got median={median!r}, beta={beta!r}", field=column
            )
        return median * np.exp(beta * stats.norm.ppf(np.clip(u, tiny, 1 - tiny)))
    if dist == "choice":
        values = spec.get("values")
        if isinstance(values, (str, bytes)) or not np.iterable(values) or len(list(values)) == 0:
            raise VbiInputError(f"choice needs a non-empty list 'values', got {values!r}", field=column)
        values = list(values)
        p = spec.get("p")
        if p is None:
            p = np.full(len(values), 1.0 / len(values))
        else:
            p = np.asarray(p, dtype=float)
            if p.shape != (len(values),) or np.any(p < 0) or not np.isclose(p.sum(), 1.0):
                raise VbiInputError(
                    f"choice weights 'p' must be {len(values)} numbers >= 0 summing to 1, got {spec.get('p')!r}",
                    field=column,
                )
        idx = np.clip(np.searchsorted(np.cumsum(p), u, side="right"), 0, len(values) - 1)
        out = np.empty(u.size, dtype=object)
        out[:] = [values[i] for i in idx]
        return out
    # constant
    value = spec["value"] if "value" in spec else None
    if value is None:
        raise VbiInputError(f"constant needs the parameter 'value', got {dict(spec)!r}", field=column)
    out = np.empty(u.size, dtype=object)
    out[:] = [value] * u.size
    return out


def _latin_hypercube(d: int, n: int, seed: int) -> np.ndarray:
    try:
        sampler = qmc.LatinHypercube(d=d, rng=np.random.default_rng(seed))
    except TypeError:  # scipy < 1.15
        sampler = qmc.LatinHypercube(d=d, seed=np.random.default_rng(seed))
    return sampler.random(n)


def sample_scenarios(
    n: int, distributions: Mapping[str, Mapping], seed: int = 0, method: str = "monte-carlo"
) -> pd.DataFrame:
    """Random scenario table of `n` rows.

    `distributions` maps a column (standard or extra) to a spec dict with a `dist` key:

    - `{"dist": "uniform", "low": a, "high": b}`; `{"dist": "loguniform", "low": a, "high": b}` (a > 0);
    - `{"dist": "normal", "mean": m, "std": s}`;
    - `{"dist": "lognormal", "median": m, "beta": b}` (b the standard deviation of the logarithm);
    - `{"dist": "choice", "values": [...], "p": [...]}` (`p` optional, default equal weights);
    - `{"dist": "integers", "low": a, "high": b}` (integers a <= k < b, as numpy);
    - `{"dist": "constant", "value": v}`.

    `method` is `"monte-carlo"` (independent uniforms from `numpy.random.default_rng(seed)`) or
    `"latin-hypercube"` (`scipy.stats.qmc.LatinHypercube` seeded with `seed`: each of the `n` equal-probability
    strata of every column holds exactly one sample); the uniforms go through each distribution's inverse CDF,
    one uniform column per spec in the order given. The table is deterministic for a given `seed`.

    **Arguments:**

    - `n`: the number of rows (>= 1).
    - `distributions`: {column: spec}, as above, in the columns' units.
    - `seed`: the seed of the uniforms.
    - `method`: `"monte-carlo"` or `"latin-hypercube"`.

    **Returns:**

    The sampled table; columns not sampled take `DEFAULT_SCENARIO`, and `scenario_id` numbers the rows
    0..N-1.
    """
    n_int = check_positive_int(n, "n")
    if not isinstance(distributions, Mapping):
        raise VbiInputError(
            f"expected a dict column -> spec, got {type(distributions).__name__}", field="distributions"
        )
    if "scenario_id" in distributions:
        raise VbiInputError("scenario_id is assigned, not sampled", field="scenario_id")
    names = list(distributions)
    for name in names:
        _check_spec(name, distributions[name])
    d = max(1, len(names))
    if method == "monte-carlo":
        u = np.random.default_rng(seed).random((n_int, d))
    elif method == "latin-hypercube":
        u = _latin_hypercube(d, n_int, seed)
    else:
        raise VbiInputError(f"expected 'monte-carlo' or 'latin-hypercube', got {method!r}", field="method")
    data = {name: _inverse_cdf(name, distributions[name], u[:, j]) for j, name in enumerate(names)}
    frame = pd.DataFrame(data, index=range(n_int))
    for name in names:  # object columns of numbers back to numbers
        if frame[name].dtype == object:
            converted = pd.to_numeric(frame[name], errors="coerce")
            if converted.notna().all():
                frame[name] = converted
    return _complete(frame)


# --------------------------------------------------------------------------------------------------------------
# files
# --------------------------------------------------------------------------------------------------------------


def scenarios_from_file(path: str | os.PathLike, *, defaults: Mapping | None = None) -> pd.DataFrame:
    """Read a scenario table from CSV (`.csv`) or Parquet (`.parquet`, `.pq`).

    Missing standard columns take `defaults`, else `DEFAULT_SCENARIO`; `scenario_id` numbers the rows 0..N-1
    when absent; extra columns are kept. An empty `pga_g` cell is NaN (use `scale`). Run `validate_scenarios` on
    the result before computing.

    **Arguments:**

    - `path`: the file.
    - `defaults`: {column: value} for the standard columns the file lacks (e.g. `[model] speed_kmh`).

    **Returns:**

    The completed table (`scenario_table`'s form).
    """
    p = Path(path)
    if not p.is_file():
        raise VbiInputError(f"no such file: {str(p)!r}", source=str(p))
    suffix = p.suffix.lower()
    if suffix == ".csv":
        frame = pd.read_csv(p, dtype={"record": str})
    elif suffix in (".parquet", ".pq"):
        frame = pd.read_parquet(p)
    else:
        raise VbiInputError(f"expected a .csv or .parquet file, got {p.suffix!r}", source=str(p))
    frame.columns = [str(c).strip() for c in frame.columns]
    return _complete(frame, source=str(p), defaults=defaults)


# --------------------------------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------------------------------


def _numeric(df: pd.DataFrame, col: str) -> tuple[np.ndarray, np.ndarray]:
    """Column as floats (default when absent) and a mask of cells that are present but not numbers."""
    if col not in df.columns:
        default = DEFAULT_SCENARIO.get(col, np.nan)
        return np.full(len(df), float(default)), np.zeros(len(df), dtype=bool)
    raw = df[col]
    values = pd.to_numeric(raw, errors="coerce")
    not_number = (values.isna() & raw.notna()).to_numpy()
    return values.to_numpy(dtype=float), not_number


def _py(value):
    """A numpy scalar as the Python one (so that messages show `-2.0`, not `np.float64(-2.0)`)."""
    return value.item() if isinstance(value, np.generic) else value


def _row_labels(df: pd.DataFrame) -> list[str]:
    """`scenario <id>` per row; `row <i> (scenario <id>)` where the id is not unique; `row <i>` without ids."""
    if "scenario_id" in df.columns:
        ids = df["scenario_id"]
        dup = ids.duplicated(keep=False).to_numpy()
        return [f"row {i} (scenario {_py(v)})" if dup[i] else f"scenario {_py(v)}" for i, v in enumerate(ids)]
    return [f"row {i}" for i in range(len(df))]


def _problem_lists(df: pd.DataFrame, records, record_duration_s) -> list[list[tuple[str, str]]]:
    """Per row, the (column, reason) pairs of everything wrong with it."""
    if not isinstance(df, pd.DataFrame):
        raise VbiInputError(f"expected a pandas DataFrame, got {type(df).__name__}", field="scenarios")
    problems: list[list[tuple[str, str]]] = [[] for _ in range(len(df))]

    def flag(mask, col, reason_of):
        for i in np.flatnonzero(mask):
            problems[i].append((col, reason_of(i)))

    def shown(col, i):
        return _py(df[col].iloc[i]) if col in df.columns else DEFAULT_SCENARIO.get(col)

    for col in _FLOAT_COLUMNS + _INT_COLUMNS:
        if col == "scenario_id" and col not in df.columns:
            continue
        values, not_number = _numeric(df, col)
        flag(not_number, col, lambda i, c=col: f"{c}={shown(c, i)!r}: expected a number")
        nan = np.isnan(values) & ~not_number
        if col in _INT_COLUMNS:
            bad = ~not_number & (~np.isfinite(values) | (values != np.round(values)) | (values < 0))
            flag(bad, col, lambda i, c=col: f"{c}={shown(c, i)!r}: expected an integer >= 0")
        elif col == "scale":
            bad = ~not_number & (~np.isfinite(values) | (values <= 0))
            flag(bad, col, lambda i: f"scale={shown('scale', i)!r}: expected a finite scale factor > 0")
        elif col == "pga_g":
            bad = ~not_number & ~nan & (~np.isfinite(values) | (values <= 0) | (values > MAX_PGA_G))
            flag(
                bad,
                col,
                lambda i: (
                    f"pga_g={shown('pga_g', i)!r}: expected a finite target PGA in "
                    f"(0, {MAX_PGA_G:g}] g (or NaN to use scale)"
                ),
            )
        elif col == "speed_kmh":
            bad = ~not_number & (~np.isfinite(values) | (values <= 0) | (values > MAX_SPEED_KMH))
            flag(
                bad,
                col,
                lambda i: (
                    f"speed_kmh={shown('speed_kmh', i)!r}: expected a finite speed in (0, {MAX_SPEED_KMH:g}] km/h"
                ),
            )
        else:  # incidence_deg, arrival_time_s
            unit = "s" if col == "arrival_time_s" else "degrees"
            bad = ~not_number & ~np.isfinite(values)
            flag(bad, col, lambda i, c=col, u=unit: f"{c}={shown(c, i)!r}: expected a finite value in {u}")

    # the model parameters a column may set (NaN: the configuration's value)
    for col, high, what in (
        ("bridge_damping_ratio", 1.0, "a damping ratio in (0, 1)"),
        ("primary_damping_scale", None, "a factor > 0"),
        ("secondary_damping_scale", None, "a factor > 0"),
    ):
        if col not in df.columns:
            continue
        values, not_number = _numeric(df, col)
        flag(not_number, col, lambda i, c=col: f"{c}={shown(c, i)!r}: expected a number")
        finite = np.isfinite(values)
        bad = ~not_number & ~np.isnan(values) & (~finite | (values <= 0) | ((values >= high) if high else False))
        flag(bad, col, lambda i, c=col, w=what: f"{c}={shown(c, i)!r}: expected {w}")

    if "scenario_id" in df.columns:
        ids = df["scenario_id"].tolist()
        first: dict = {}
        for i, v in enumerate(ids):
            key = v
            if key in first:
                problems[i].append(("scenario_id", f"duplicate scenario_id {_py(v)!r} (also at row {first[key]})"))
            else:
                first[key] = i

    record_names = df["record"].astype(str).tolist() if "record" in df.columns else [SYNTHETIC] * len(df)
    if records is not None:
        known = {str(r) for r in records} | {SYNTHETIC}
        for i, name in enumerate(record_names):
            if name not in known:
                close = difflib.get_close_matches(name, sorted(known), n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                problems[i].append(("record", f"record={name!r}: not in the record suite{hint}"))
    if record_duration_s is not None:
        arrival, _ = _numeric(df, "arrival_time_s")
        for i, name in enumerate(record_names):
            duration = record_duration_s.get(name)
            if duration is not None and np.isfinite(arrival[i]) and arrival[i] < -float(duration):
                problems[i].append(
                    (
                        "arrival_time_s",
                        f"arrival_time_s={float(arrival[i])!r} < -{float(duration):g} s (the "
                        f"duration of record {name!r}): the shaking is over before the train "
                        "reaches the deck",
                    )
                )
    return problems


def scenario_problems(
    df: pd.DataFrame, *, records: Collection[str] | None = None, record_duration_s: Mapping[str, float] | None = None
) -> pd.Series:
    """What is wrong with each scenario, without raising. A campaign can record the bad rows as failed in its
    results while the others complete. Checks as `validate_scenarios`.

    **Arguments:**

    - `df`: the scenario table.
    - `records`: the known record names ("synthetic" is always known); None: not checked.
    - `record_duration_s`: {record name: duration, s}; None: arrival times not checked against them.

    **Returns:**

    A Series of strings aligned with `df`'s index: the empty string for a good row, else the reasons joined
    by "; ".
    """
    problems = _problem_lists(df, records, record_duration_s)
    return pd.Series(
        ["; ".join(reason for _, reason in p) for p in problems], index=df.index, name="problem", dtype=object
    )


def validate_scenarios(
    df: pd.DataFrame, *, records: Collection[str] | None = None, record_duration_s: Mapping[str, float] | None = None
) -> pd.DataFrame:
    """Check a scenario table before any compute; raise `VbiInputError` on the first bad row.

    The error names the row (`scenario <id>`, or `row <i>` without a `scenario_id` column), the column and the
    value. Checked: `scale` finite and > 0; `pga_g` in (0, `MAX_PGA_G`] (2 g), or NaN (use `scale`);
    `speed_kmh` in (0, `MAX_SPEED_KMH`] (500 km/h); `arrival_time_s` and `incidence_deg` finite;
    `bridge_damping_ratio` in (0, 1) and the damping scales > 0 where given (NaN: the configuration's); `seed`,
    `irregularity_seed` and `scenario_id`
    integers >= 0; `scenario_id` unique; `record` one of `records` (a collection of record names; "synthetic"
    is always known) when `records` is given; and, when `record_duration_s` (record name -> duration, s) is
    given, `arrival_time_s` >= -duration (else the shaking is over before the train reaches the deck). Missing
    standard columns are fine (they take their defaults), and unknown columns are kept as extra parameters.

    **Arguments:**

    - `df`: the scenario table.
    - `records`: the known record names; None: not checked.
    - `record_duration_s`: {record name: duration, s}; None: arrival times not checked against them.

    **Returns:**

    The completed table (`scenarios_from_file`'s form: defaults filled in, standard columns first).
    """
    problems = _problem_lists(df, records, record_duration_s)
    labels = _row_labels(df)
    for i, p in enumerate(problems):
        if p:
            column, reason = p[0]
            more = f" (and {len(p) - 1} more problem(s) in this row)" if len(p) > 1 else ""
            raise VbiInputError(reason + more, source=labels[i], field=column)
    return _complete(df)
