"""Resumable Parquet store of a campaign's results.

Layout of a campaign directory `DIR`:

- `DIR/config.json`: the campaign's configuration dict, the chunk size and the `vbi-jax` version that started
  it (JSON rather than TOML so that any JSON-representable value, `None` included, round-trips);
- `DIR/scenarios.parquet`: the full scenario table;
- `DIR/results/chunk-00000.parquet`, `chunk-00001.parquet`, ...: one file per finished chunk of `chunk_size`
  consecutive scenarios.

A campaign grown with `extend` (more scenarios appended, e.g. a larger Monte Carlo sample) records in
`config.json` its `segments`: the row count after each growth (`[24, 32]`). Chunks never straddle a segment
boundary, so the chunks finished before the growth keep their rows and files; `scenarios.parquet` rows past
the last segment do not belong to the campaign (a growth interrupted between its two writes).

Every file is written atomically: to a temporary file `.<name>.tmp-<random>` in the same folder, flushed and
fsynced, then renamed over the final name with `os.replace`. A process killed at any moment (SIGKILL included)
leaves either no chunk file or a complete one, never a partial one; the temporary names start with "." and do
not end in `.parquet`, so `pandas.read_parquet(DIR / "results")` never sees them, and `initialise` removes the
stale ones. Running the same campaign again into the same directory resumes it: only `pending()` chunks remain.
A chunk with a row refused for its inputs (status bit `Status.INPUT`: an unreadable record, a record missing
from the folder, a bad value) is written but not done: it stays pending, so a rerun after the inputs are
fixed computes it again (`input_refused`).
"""

from __future__ import annotations

import io
import json
import os
import uuid
import warnings
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from .._errors import VbiInputError, check_positive_int
from .._status import Status

CONFIG_FILE = "config.json"
SCENARIOS_FILE = "scenarios.parquet"
RESULTS_DIR = "results"
_TMP_MARK = ".tmp-"


def package_version() -> str:
    """The installed `vbi-jax` version (without importing the package), "0.1.0" when not installed."""
    try:
        return metadata.version("vbi-jax")
    except metadata.PackageNotFoundError:
        return "0.1.0"


def chunk_name(index: int) -> str:
    """File name of chunk `index`'s results, e.g. `chunk-00003.parquet`."""
    return f"chunk-{int(index):05d}.parquet"


def _normalise(config) -> dict:
    """The configuration as it reads back from JSON (tuples become lists, keys strings, paths strings)."""
    try:
        return json.loads(json.dumps(config, sort_keys=True, default=str))
    except (TypeError, ValueError) as e:
        raise VbiInputError(f"the configuration is not JSON-serialisable: {e}", field="config") from None


def _fsync_dir(folder: Path) -> None:
    """Make a rename in `folder` durable (POSIX; a no-op where directories cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _atomic_write(path: Path, write) -> None:
    """Call `write(file)` on a temporary file next to `path`, fsync it and `os.replace` it onto `path`."""
    tmp = path.with_name(f".{path.name}{_TMP_MARK}{uuid.uuid4().hex}")
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass
        raise
    _fsync_dir(path.parent)


class CampaignStore:
    """The results store of one campaign in `directory` (see the module docstring for the layout).

    Typical use::

        store = CampaignStore(out)
        store.initialise(config, scenarios, chunk_size=64)   # fresh: writes; existing: checks, then resumes
        for index, chunk in store.chunks():
            if index in store.pending():
                store.write_chunk(index, run(chunk))
        table = store.results()

    A store opened on an existing directory without `initialise` can read it (`chunks`, `pending`, `results`).
    """

    def __init__(self, directory: str | os.PathLike):
        self.directory = Path(directory)
        self.config_path = self.directory / CONFIG_FILE
        self.scenarios_path = self.directory / SCENARIOS_FILE
        self.results_dir = self.directory / RESULTS_DIR
        self._meta: dict | None = None
        self._scenarios: pd.DataFrame | None = None

    def __repr__(self) -> str:
        return f"CampaignStore({str(self.directory)!r})"

    # ------------------------------------------------------------------------------------------------ set-up

    def initialise(self, config: dict, scenarios: pd.DataFrame, chunk_size: int) -> bool:
        """Start or resume the campaign; returns True when it resumes an existing one.

        On a fresh (absent or empty) directory, writes `scenarios.parquet` then `config.json` (the latter last:
        its presence marks a complete set-up). On a directory that already holds a campaign, checks that
        `config`, `chunk_size` and `scenarios` are identical to the stored ones, else raises `VbiInputError`
        (the directory holds a different campaign); a different `vbi-jax` version only warns. Stale temporary
        files of an interrupted run are removed either way.

        `scenarios` needs a unique integer `scenario_id` column; `chunk_size` is the number of consecutive
        scenarios per results file.
        """
        if not isinstance(scenarios, pd.DataFrame):
            raise VbiInputError(f"expected a pandas DataFrame, got {type(scenarios).__name__}", field="scenarios")
        if "scenario_id" not in scenarios.columns:
            raise VbiInputError("the scenario table has no scenario_id column", field="scenario_id")
        dup = scenarios["scenario_id"].duplicated()
        if dup.any():
            raise VbiInputError(f"duplicate scenario_id {scenarios['scenario_id'][dup].iloc[0]!r}", field="scenario_id")
        chunk_size_int = check_positive_int(chunk_size, "chunk_size")
        meta = {"vbi_jax_version": package_version(), "chunk_size": chunk_size_int, "config": _normalise(config)}
        new_scenarios = self._roundtrip(scenarios.reset_index(drop=True))

        if self.directory.exists() and not self.directory.is_dir():
            raise VbiInputError("exists and is not a directory; choose another --out", source=str(self.directory))
        if self.config_path.is_file():
            self._check_same(meta, new_scenarios)
            self._clean_temporaries()
            self._meta = self._read_meta()
            self._scenarios = self._read_scenarios(self._meta)
            return True

        if self.directory.is_dir():
            ours = {SCENARIOS_FILE, RESULTS_DIR}
            foreign = [p.name for p in self.directory.iterdir() if p.name not in ours and _TMP_MARK not in p.name]
            finished = list(self.results_dir.glob("chunk-*.parquet")) if self.results_dir.is_dir() else []
            if foreign or finished:
                raise VbiInputError(
                    f"the directory is not empty and holds no campaign ({CONFIG_FILE} missing; "
                    f"found {sorted(foreign + [p.name for p in finished])[:5]}); choose another "
                    "--out",
                    source=str(self.directory),
                )
        self.results_dir.mkdir(parents=True, exist_ok=True)
        self._clean_temporaries()
        _atomic_write(self.scenarios_path, lambda f: new_scenarios.to_parquet(f, index=False))
        text = json.dumps(meta, indent=2, sort_keys=True).encode()
        _atomic_write(self.config_path, lambda f: f.write(text))
        self._meta, self._scenarios = meta, new_scenarios
        return False

    @staticmethod
    def _roundtrip(frame: pd.DataFrame) -> pd.DataFrame:
        """`frame` as it reads back from Parquet (so that a stored table compares equal to a new one)."""
        buf = io.BytesIO()
        frame.to_parquet(buf, index=False)
        buf.seek(0)
        return pd.read_parquet(buf)

    def _check_same(self, meta: dict, scenarios: pd.DataFrame) -> None:
        old = self._read_meta()
        hint = "; choose another --out for a new campaign, or rerun with the same inputs to resume"
        if old.get("config") != meta["config"]:
            keys = sorted(set(old.get("config", {})) | set(meta["config"]))
            diff = [k for k in keys if old.get("config", {}).get(k) != meta["config"].get(k)]
            raise VbiInputError(
                f"the directory holds a different campaign (configuration differs in {diff[:5]}){hint}",
                source=str(self.directory),
                field="config",
            )
        if old.get("chunk_size") != meta["chunk_size"]:
            raise VbiInputError(
                f"the directory holds a different campaign (chunk_size {old.get('chunk_size')} "
                f"there, {meta['chunk_size']} now){hint}",
                source=str(self.directory),
                field="chunk_size",
            )
        stored = self._read_scenarios()
        if list(stored.columns) != list(scenarios.columns) or not stored.equals(scenarios):
            raise VbiInputError(
                f"the directory holds a different campaign (its scenario table differs: "
                f"{len(stored)} rows, columns {list(stored.columns)} there; {len(scenarios)} "
                f"rows, columns {list(scenarios.columns)} now){hint}",
                source=str(self.directory),
                field="scenarios",
            )
        if old.get("vbi_jax_version") != meta["vbi_jax_version"]:
            warnings.warn(
                f"{self.directory}: campaign started with vbi-jax {old.get('vbi_jax_version')}, "
                f"resumed with {meta['vbi_jax_version']}",
                stacklevel=3,
            )

    def _clean_temporaries(self) -> None:
        for folder in (self.directory, self.results_dir):
            if folder.is_dir():
                for p in folder.iterdir():
                    if p.name.startswith(".") and _TMP_MARK in p.name:
                        try:
                            p.unlink()
                        except FileNotFoundError:
                            pass

    def _read_meta(self) -> dict:
        if not self.config_path.is_file():
            raise VbiInputError(
                f"no campaign here ({CONFIG_FILE} missing); call initialise first", source=str(self.directory)
            )
        try:
            return json.loads(self.config_path.read_text())
        except ValueError as e:
            raise VbiInputError(f"unreadable {CONFIG_FILE}: {e}", source=str(self.directory)) from None

    def _read_scenarios(self, meta: dict | None = None) -> pd.DataFrame:
        frame = pd.read_parquet(self.scenarios_path)
        segments = (meta if meta is not None else self._read_meta()).get("segments")
        return frame.iloc[: int(segments[-1])] if segments else frame

    def extend(self, config: dict, scenarios: pd.DataFrame) -> pd.DataFrame:
        """Grow the campaign: append the rows `scenarios` (new `scenario_id`s, the stored columns) after the
        stored ones as a new segment (its own chunks; the finished chunks stay as they are) and store `config`
        as the campaign's configuration. Returns the whole scenario table. Deciding that the grown campaign is
        the same campaign (e.g. only a nested sample's size grew) is the caller's job.

        Three atomic writes, each leaving a consistent campaign if the process dies after it: `config.json`
        with the present segments, `scenarios.parquet` with the new rows, `config.json` with the new
        configuration and segments."""
        meta = self._read_meta()
        old = self._read_scenarios(meta)
        if not isinstance(scenarios, pd.DataFrame) or list(scenarios.columns) != list(old.columns):
            got = list(scenarios.columns) if isinstance(scenarios, pd.DataFrame) else type(scenarios).__name__
            raise VbiInputError(
                f"the new scenarios need the stored columns {list(old.columns)}, got {got}",
                source=str(self.directory),
                field="scenarios",
            )
        clash = sorted(set(scenarios["scenario_id"].tolist()) & set(old["scenario_id"].tolist()))
        if clash or scenarios["scenario_id"].duplicated().any():
            raise VbiInputError(
                f"the new scenarios repeat scenario_id {clash[:5] or 'among themselves'}",
                source=str(self.directory),
                field="scenario_id",
            )
        segments = [int(x) for x in meta.get("segments", [len(old)])]
        if "segments" not in meta:  # first: the rows that belong to the campaign now, before the table grows
            marked = {**meta, "segments": segments}
            text = json.dumps(marked, indent=2, sort_keys=True).encode()
            _atomic_write(self.config_path, lambda f: f.write(text))
        table = self._roundtrip(pd.concat([old, scenarios], ignore_index=True))
        _atomic_write(self.scenarios_path, lambda f: table.to_parquet(f, index=False))
        grown = {**meta, "config": _normalise(config), "segments": segments + [len(table)]}
        text = json.dumps(grown, indent=2, sort_keys=True).encode()
        _atomic_write(self.config_path, lambda f: f.write(text))
        self._meta, self._scenarios = grown, table
        return table

    # ------------------------------------------------------------------------------------------------ reading

    @property
    def config(self) -> dict:
        """The campaign's configuration dict (as stored, i.e. after a JSON round trip)."""
        if self._meta is None:
            self._meta = self._read_meta()
        return self._meta["config"]

    @property
    def version(self) -> str:
        """The `vbi-jax` version that started the campaign."""
        if self._meta is None:
            self._meta = self._read_meta()
        return self._meta["vbi_jax_version"]

    @property
    def chunk_size(self) -> int:
        """Number of consecutive scenarios per results file."""
        if self._meta is None:
            self._meta = self._read_meta()
        return int(self._meta["chunk_size"])

    @property
    def scenarios(self) -> pd.DataFrame:
        """The full scenario table."""
        if self._scenarios is None:
            if self._meta is None:
                self._meta = self._read_meta()
            self._scenarios = self._read_scenarios(self._meta)
        return self._scenarios

    def _chunk_bounds(self) -> list[tuple[int, int]]:
        """(first row, end row) of each chunk: `chunk_size` consecutive rows, restarting at each segment."""
        cs = self.chunk_size
        ends = self._meta.get("segments") or [len(self.scenarios)]
        bounds, start = [], 0
        for end in ends:
            bounds += [(a, min(a + cs, int(end))) for a in range(start, int(end), cs)]
            start = int(end)
        return bounds

    @property
    def n_chunks(self) -> int:
        """Number of chunks, ceil(n_scenarios / chunk_size) (per segment of a grown campaign)."""
        return len(self._chunk_bounds())

    def chunk(self, index: int) -> pd.DataFrame:
        """The scenario rows of chunk `index` (rows index*chunk_size up to (index+1)*chunk_size; in a grown
        campaign, counted from the start of the chunk's segment)."""
        index = self._check_index(index)
        a, b = self._chunk_bounds()[index]
        return self.scenarios.iloc[a:b]

    def chunks(self) -> list[tuple[int, pd.DataFrame]]:
        """All chunks as (chunk_index, scenario DataFrame slice), in order."""
        return [(i, self.chunk(i)) for i in range(self.n_chunks)]

    def chunk_path(self, index: int) -> Path:
        """Path of chunk `index`'s results file."""
        return self.results_dir / chunk_name(index)

    def finished(self) -> list[int]:
        """Indices of the chunks with a results file."""
        return [i for i in range(self.n_chunks) if self.chunk_path(i).is_file()]

    def input_refused(self) -> list[int]:
        """Indices of the finished chunks with a row refused for its inputs (status bit `Status.INPUT`)."""
        out = []
        for i in self.finished():
            path = self.chunk_path(i)
            if "status" not in pq.read_schema(path).names:
                continue
            status = pd.read_parquet(path, columns=["status"])["status"].to_numpy()
            if np.any((status.astype(np.int64) & int(Status.INPUT)) != 0):
                out.append(i)
        return out

    def pending(self) -> list[int]:
        """Indices of the chunks to run, in order: those without a results file yet, and those with a row
        refused for its inputs (`input_refused`: computed again once the inputs are fixed)."""
        refused = set(self.input_refused())
        return [i for i in range(self.n_chunks) if i in refused or not self.chunk_path(i).is_file()]

    def is_complete(self) -> bool:
        """True when every chunk has its results file and no row was refused for its inputs."""
        return not self.pending()

    def results(self) -> pd.DataFrame:
        """All finished chunks' results concatenated, sorted by `scenario_id`, index reset (an empty DataFrame
        when none is finished). Equal to `pandas.read_parquet(DIR / "results")` sorted the same way."""
        files = (
            [self.chunk_path(i) for i in self.finished()]
            if self.config_path.is_file()
            else sorted(self.results_dir.glob("chunk-*.parquet"))
        )
        if not files:
            return pd.DataFrame()
        frame = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
        return frame.sort_values("scenario_id", kind="stable").reset_index(drop=True)

    # ------------------------------------------------------------------------------------------------ writing

    def _check_index(self, index) -> int:
        try:
            i = int(index)
        except (TypeError, ValueError):
            raise VbiInputError(f"expected a chunk index, got {index!r}", field="index") from None
        if i != index or not 0 <= i < self.n_chunks:
            raise VbiInputError(f"expected a chunk index in 0..{self.n_chunks - 1}, got {index!r}", field="index")
        return i

    def write_chunk(self, index: int, results: pd.DataFrame) -> Path:
        """Write chunk `index`'s results atomically; returns the file's path.

        `results` needs one row per scenario of the chunk, identified by `scenario_id` (exactly the chunk's
        ids: none missing, none extra, none twice); it is written sorted by `scenario_id`. When other chunks are
        already written, the new one is cast to their Parquet schema (e.g. an all-missing text column) so that
        the results folder reads as one dataset; a chunk that cannot be cast, or has other columns, is refused.
        Writing a finished chunk again replaces it.
        """
        index = self._check_index(index)
        if not isinstance(results, pd.DataFrame):
            raise VbiInputError(f"expected a pandas DataFrame, got {type(results).__name__}", field="results")
        if "scenario_id" not in results.columns:
            raise VbiInputError("the chunk's results have no scenario_id column", field="scenario_id")
        expected = self.chunk(index)["scenario_id"].to_numpy()
        got = results["scenario_id"].to_numpy()
        if len(got) != len(expected) or not np.array_equal(np.sort(got), np.sort(expected)):
            missing = sorted(set(expected.tolist()) - set(got.tolist()))
            extra = sorted(set(got.tolist()) - set(expected.tolist()))
            raise VbiInputError(
                f"chunk {index}: expected one row per scenario_id {expected.min()}.."
                f"{expected.max()} ({len(expected)} rows), got {len(got)} rows (missing "
                f"{missing[:5]}, extra {extra[:5]})",
                field="scenario_id",
            )
        frame = results.sort_values("scenario_id", kind="stable").reset_index(drop=True)
        table = pa.Table.from_pandas(frame, preserve_index=False)
        others = [i for i in self.finished() if i != index]
        if others:
            schema = pq.read_schema(self.chunk_path(others[0]))
            if set(schema.names) != set(table.schema.names):
                raise VbiInputError(
                    f"chunk {index}: columns {sorted(table.schema.names)} differ from those of "
                    f"the chunks already written {sorted(schema.names)}",
                    field="results",
                )
            try:
                table = pa.Table.from_pandas(frame[schema.names], schema=schema, preserve_index=False)
            except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError, ValueError) as e:
                raise VbiInputError(
                    f"chunk {index}: column types differ from those of the chunks already written ({e})",
                    field="results",
                ) from None
        self.results_dir.mkdir(parents=True, exist_ok=True)
        path = self.chunk_path(index)
        _atomic_write(path, lambda f: pq.write_table(table, f))
        return path
