"""A campaign's real throughput: the wall clock of one `run_campaign` call from its start, or from the
command line's (its imports, set-up, compilation and every chunk included), its record in
DIR/throughput.json (`write_throughput`), the line the campaign verb prints (`throughput_text`) and the
progress bar over the scenarios that shows it (`CampaignBar`).

The first result of a call comes after the set-up and the compilation of the run programs; in a pool of
worker processes each worker's first chunk carries its own start-up. The steady rate is therefore taken
over the chunks that finish after the first round (one chunk per process running chunks at once).
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

from tqdm.auto import tqdm

from ._report_text import throughput_text as throughput_text  # the one line the verb and the report print

#: the file of a campaign folder that holds the throughput of the last call that computed rows
THROUGHPUT_FILE = "throughput.json"


def _clock_text(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


class CampaignClock:
    """The wall clock of one `run_campaign` call: its start, and the time and size of each chunk as it
    finishes.

    Arguments:
        workers: the processes that run chunks at once (1 in this process; the pool's size).
        mode: how the chunks run (`"shared"`, `"sequential"`, `"vmap"`).
        start: the call's start (`time.perf_counter()` seconds; None: now).
    """

    def __init__(self, workers: int, mode: str, start: float | None = None):
        self.workers, self.mode = max(int(workers), 1), str(mode)
        self.start = time.perf_counter() if start is None else float(start)
        self.finished: list[tuple[float, int]] = []  # (s since the start, rows) per chunk, in finishing order

    def elapsed(self) -> float:
        """Seconds since the call's start."""
        return time.perf_counter() - self.start

    def chunk_done(self, n: int) -> None:
        """Note a chunk of `n` scenarios finished now."""
        self.finished.append((self.elapsed(), int(n)))

    @property
    def n_done(self) -> int:
        """Scenarios computed so far in this call."""
        return sum(n for _, n in self.finished)

    def steady_rate(self) -> float:
        """Scenarios a minute after the first round of chunks (NaN until a chunk finished after it)."""
        first = min(self.workers, len(self.finished))
        later = self.finished[first:]
        if not later:
            return math.nan
        span = later[-1][0] - self.finished[first - 1][0]
        return 60.0 * sum(n for _, n in later) / span if span > 0 else math.nan

    def seconds_left(self, total: int) -> tuple[float | None, bool]:
        """The time left to compute `total` scenarios in this call.

        Arguments:
            total: the scenarios this call computes.

        Returns:
            (seconds, steady): at the steady rate where known (`steady` True), else at the rate so far,
            set-up and compilation included (an upper bound: `steady` False); (None, False) before the first
            result.
        """
        left = max(int(total) - self.n_done, 0)
        rate = self.steady_rate()
        if math.isfinite(rate) and rate > 0:
            return 60.0 * left / rate, True
        if self.n_done and self.elapsed() > 0:
            return left * self.elapsed() / self.n_done, False
        return None, False

    def record(self) -> dict:
        """The call's throughput (the keys of DIR/throughput.json).

        Returns:
            `n_scenarios` (rows computed in this call), `wall_s` (the call's wall time, s), `compile_s` (s
            before the first chunk result: set-up and compilation), `scenarios_per_minute` (over the wall
            time), `steady_scenarios_per_minute` (after the first round of chunks, one per process; NaN
            without a chunk after it), `workers` and `mode`.
        """
        wall = self.elapsed()
        n = self.n_done
        return {
            "n_scenarios": int(n),
            "wall_s": float(wall),
            "compile_s": float(self.finished[0][0]) if self.finished else math.nan,
            "scenarios_per_minute": 60.0 * n / wall if wall > 0 else math.nan,
            "steady_scenarios_per_minute": float(self.steady_rate()),
            "workers": int(self.workers),
            "mode": self.mode,
        }


def write_throughput(out, record: dict) -> Path:
    """Write a call's throughput to DIR/throughput.json (atomically).

    Arguments:
        out: the campaign's folder.
        record: `CampaignClock.record()`.

    Returns:
        The file's path.
    """
    path = Path(out) / THROUGHPUT_FILE
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(record, indent=1) + "\n")
    os.replace(tmp, path)
    return path


class CampaignBar:
    """The progress bar over a call's scenarios, shown once the first chunk is back: the elapsed time from
    the call's start (set-up and compilation included), the rate over that time, and the time left at the
    steady rate (after the first round of chunks), or, until that is measured, at the rate so far (an
    upper bound, said so).

    Arguments:
        clock: the call's `CampaignClock`.
        total: the scenarios this call computes.
        enabled: show it.
    """

    def __init__(self, clock: CampaignClock, total: int, enabled: bool = True):
        self.clock, self.total, self.enabled = clock, int(total), enabled
        self.bar = None

    def postfix(self) -> str:
        """The bar's text after the counts: elapsed, rate so far, time left."""
        t = self.clock.elapsed()
        done = self.clock.n_done
        rate = 60.0 * done / t if t > 0 else math.nan
        left, steady = self.clock.seconds_left(self.total)
        text = f"{_clock_text(t)} since the start, {rate:.1f} a minute (set-up and compilation included)"
        if left is not None and done < self.total:
            how = "at the rate after the first round" if steady else "at most, at the rate so far"
            text += f", about {_clock_text(left)} left ({how})"
        return text

    def update(self) -> None:
        """Show the clock's state (call after each `CampaignClock.chunk_done`)."""
        if not self.enabled:
            return
        if self.bar is None:
            self.bar = tqdm(
                total=self.total,
                desc="campaign",
                # tqdm's {postfix} is ", " and the postfix string
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} scenarios{postfix}",
                dynamic_ncols=True,
            )
        self.bar.n = self.clock.n_done
        self.bar.set_postfix_str(self.postfix(), refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        """Close the bar (if shown)."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None
