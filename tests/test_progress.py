"""Progress of set-up and compilation (`Stage`): the elapsed time while it runs, the time left from the
last run of the same stage on this machine, and what it took at the end."""

import io
import json
import time

import jax
import pytest

from vbi_jax._progress import Stage, last_time, record_time


@pytest.fixture
def cache_dir(tmp_path):
    old = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", str(tmp_path))
    yield tmp_path
    jax.config.update("jax_compilation_cache_dir", old)


def test_stage_keeps_its_time_and_estimates_the_next(cache_dir):
    out = io.StringIO()
    with Stage("compiling", key="test:stage", file=out, interval=0.05) as st:
        time.sleep(0.3)
    assert 0.3 <= st.elapsed < 5.0
    assert abs(last_time("test:stage") - st.elapsed) < 1e-3  # kept, to the millisecond
    # kept to the millisecond (rounded): a 0.3004 s stage is kept as 0.3
    assert json.loads((cache_dir / "vbi-jax-stage-times.json").read_text())["test:stage"] >= 0.3
    text = out.getvalue()
    assert "no earlier run to estimate from" in text and f"compiling: done in {st.elapsed:.1f} s" in text
    out = io.StringIO()
    record_time("test:stage", 30.0)
    with Stage("compiling", key="test:stage", file=out, interval=0.05):
        time.sleep(0.2)
    assert "about 30 s left" in out.getvalue() or "about 29 s left" in out.getvalue()


def test_stage_off_shows_and_keeps_nothing(cache_dir):
    out = io.StringIO()
    with Stage("set-up", key="test:off", enabled=False, file=out):
        pass
    assert out.getvalue() == "" and last_time("test:off") is None


def test_stage_failure_keeps_no_time(cache_dir):
    out = io.StringIO()
    with pytest.raises(RuntimeError):
        with Stage("set-up", key="test:fail", file=out, interval=0.05):
            raise RuntimeError("boom")
    assert last_time("test:fail") is None and "done in" not in out.getvalue()


def test_no_cache_no_estimates(tmp_path):
    old = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", None)
    try:
        record_time("test:none", 3.0)
        assert last_time("test:none") is None
    finally:
        jax.config.update("jax_compilation_cache_dir", old)
