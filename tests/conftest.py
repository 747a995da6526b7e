"""Session set-up: one persistent XLA compilation cache for the test run and the subprocesses it starts
(command-line tests, the kill-and-resume test), so a program compiled once is not compiled again."""

import os
import tempfile
from pathlib import Path

_CACHE = Path(os.environ.get("VBI_TEST_XLA_CACHE", Path(tempfile.gettempdir()) / "vbi-jax-test-xla-cache"))
_CACHE.mkdir(parents=True, exist_ok=True)
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(_CACHE))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "1")
os.environ.setdefault("VBI_JAX_CACHE", str(_CACHE))

import jax  # noqa: E402

jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
