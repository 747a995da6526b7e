"""Progress of the long waits that are not a loop over scenarios: set-up and compilation.

`Stage(desc, key)` shows a line that counts the seconds while the block runs (a thread refreshes it) and,
when this machine has run the same stage before (`key`: the stage and the shapes that set its cost), the
time that is probably left: the last time taken is kept in `vbi-jax-stage-times.json` in the persistent
compilation cache's folder (none without one; nothing is kept when the display is off). At the end the line says how
long the stage took.
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time
from pathlib import Path

import jax
from tqdm.auto import tqdm


def _times_file() -> Path | None:
    try:
        cache = jax.config.jax_compilation_cache_dir
    except Exception:  # noqa: BLE001  (no JAX config: no estimates)
        return None
    return Path(cache) / "vbi-jax-stage-times.json" if cache else None


def _load() -> dict:
    f = _times_file()
    if f is None or not f.is_file():
        return {}
    try:
        data = json.loads(f.read_text())
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def last_time(key: str) -> float | None:
    """Seconds the stage `key` took the last time on this machine (None: never, or no cache)."""
    v = _load().get(key)
    return float(v) if isinstance(v, (int, float)) and v > 0 else None


def record_time(key: str, seconds: float) -> None:
    """Keep `seconds` as the time of stage `key` (written atomically; silently skipped without a cache)."""
    f = _times_file()
    if f is None:
        return
    data = _load()
    data[key] = round(float(seconds), 3)
    tmp = f.with_name(f"{f.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(json.dumps(data, sort_keys=True))
        os.replace(tmp, f)
    except OSError:
        tmp.unlink(missing_ok=True)


def _fmt(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 60}:{s % 60:02d}" if s >= 60 else f"{s} s"


class Stage:
    """A context manager: `with Stage("compiling the run program", key="compile:...") as st: ...`.

    Shows `desc`, the seconds elapsed and, from `last_time(key)`, about how long is left (the bar fills
    towards the last time taken); `enabled=False` shows nothing. `st.elapsed` after the block."""

    def __init__(self, desc: str, key: str | None = None, *, enabled: bool = True, file=None, interval: float = 1.0):
        self.desc, self.key, self.enabled = desc, key, enabled
        self.file = file if file is not None else sys.stderr
        self.interval = interval
        self.estimate = last_time(key) if key else None
        self.elapsed = 0.0
        self._stop = threading.Event()
        self._bar = None
        self._thread = None

    def _postfix(self, t: float) -> str:
        if self.estimate is None:
            return "no earlier run to estimate from"
        left = self.estimate - t
        return (
            (f"about {_fmt(left)} left" if left >= 1 else "under 1 s left")
            if left > 0
            else f"longer than last time ({_fmt(self.estimate)})"
        )

    def _tick(self):
        while not self._stop.wait(self.interval):
            t = time.perf_counter() - self._t0
            if self._bar is not None:
                if self.estimate:
                    self._bar.n = min(t, 0.99 * self.estimate)
                self._bar.set_postfix_str(self._postfix(t), refresh=False)
                self._bar.refresh()

    def __enter__(self):
        self._t0 = time.perf_counter()
        if self.enabled:
            fmt = "{desc}: {bar} {elapsed} elapsed{postfix}" if self.estimate else "{desc}: {elapsed} elapsed{postfix}"
            self._bar = tqdm(
                total=self.estimate or None,
                desc=self.desc,
                file=self.file,
                bar_format=fmt,
                leave=False,
                dynamic_ncols=True,
                mininterval=0.0,
            )
            self._bar.set_postfix_str(self._postfix(0.0))
            self._thread = threading.Thread(target=self._tick, daemon=True, name="vbi-jax-stage")
            self._thread.start()
        return self

    def __exit__(self, exc_type, exc, tb):
        self.elapsed = time.perf_counter() - self._t0
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        if self._bar is not None:
            self._bar.close()
            if exc_type is None:
                print(f"{self.desc}: done in {self.elapsed:.1f} s", file=self.file, flush=True)
        if exc_type is None and self.key and self.enabled:
            record_time(self.key, self.elapsed)
        return False
