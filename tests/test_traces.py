"""Traced programs kept across processes (`vbi_jax._traces`): a second process loads a program's trace
instead of tracing it and gets the same outputs as `eqx.filter_jit`; the key tells apart what a trace
depends on; what cannot be kept is traced as `eqx.filter_jit` does."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from vbi_jax import _traces


class _Spring(eqx.Module):
    k: jax.Array
    label: str = eqx.field(static=True)


def _force(spring, x, *, scale):
    return _Spring(spring.k * x * scale + jnp.sin(x), spring.label + "!"), (x**2).sum()


_SCRIPT = textwrap.dedent(
    """
    import json, sys
    import jax
    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_compilation_cache_dir", sys.argv[1])
    import equinox as eqx, jax.numpy as jnp
    from vbi_jax import _traces

    class Spring(eqx.Module):
        k: jax.Array
        label: str = eqx.field(static=True)

    traced = []

    def force(spring, x, *, scale):
        traced.append(1)  # runs only while tracing
        return Spring(spring.k * x * scale + jnp.sin(x), spring.label + "!"), (x ** 2).sum()

    out, total = _traces.cached_call("force", force, Spring(jnp.ones(3), "a"), jnp.arange(3.0), scale=2.0)
    print(json.dumps({"traced": len(traced), "k": out.k.tolist(), "label": out.label, "total": float(total)}))
    """
)


def _run(cache: str) -> dict:
    import json

    env = dict(os.environ, JAX_PLATFORMS="cpu")
    done = subprocess.run([sys.executable, "-c", _SCRIPT, cache], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_second_process_loads_the_trace_instead_of_tracing(tmp_path):
    first, second = _run(str(tmp_path)), _run(str(tmp_path))
    assert first["traced"] == 1 and second["traced"] == 0  # the second process did not trace
    assert len(list((tmp_path / _traces.TRACE_FOLDER).glob("*.pkl"))) == 1
    x = np.arange(3.0)
    expected = 2.0 * x + np.sin(x)
    for r in (first, second):
        np.testing.assert_allclose(r["k"], expected, rtol=1e-15)
        assert r["label"] == "a!" and r["total"] == 5.0  # the static output and the structure restored


def test_outputs_equal_filter_jit_and_the_key_tells_apart_what_a_trace_depends_on():
    spring, x = _Spring(jnp.asarray([1.0, 2.0, 3.0]), "s"), jnp.asarray([0.1, 0.2, 0.3])
    got = _traces.cached_call("force-test", _force, spring, x, scale=1.5)
    want = eqx.filter_jit(_force)(spring, x, scale=1.5)
    np.testing.assert_array_equal(np.asarray(got[0].k), np.asarray(want[0].k))
    assert got[0].label == "s!" and float(got[1]) == float(want[1])

    def key(*args, name="force-test", **kwargs):
        dyn, static = eqx.partition((args, kwargs), eqx.is_array)
        return _traces._key("call", name, dyn, static)

    base = key(spring, x, scale=1.5)
    assert key(_Spring(jnp.asarray([4.0, 5.0, 6.0]), "s"), x + 1.0, scale=1.5) == base  # values are traced
    others = [
        key(spring, x, scale=2.5),  # a static number
        key(_Spring(spring.k, "t"), x, scale=1.5),  # a static field
        key(spring, jnp.zeros(4), scale=1.5),  # a shape
        key(spring, x.astype(jnp.float32), scale=1.5),  # a dtype
        key(spring, jnp.asarray(0.5), scale=1.5),  # a shape (scalar)
        key(spring, x, scale=1.5, name="other"),  # the program
    ]
    assert len({base, *others}) == len(others) + 1
    weak, strong = key(spring, jnp.asarray(0.5), scale=1.5), key(spring, jnp.asarray(0.5, jnp.float64), scale=1.5)
    assert weak != strong  # a weak type traces another program


def test_what_cannot_be_kept_is_traced_as_filter_jit_does(tmp_path, monkeypatch):
    spring, x = _Spring(jnp.ones(3), "s"), jnp.arange(3.0)
    # a static part that does not pickle (a lambda): traced in memory, the same outputs
    got = _traces.cached_call("force-lambda", lambda s, y, f: _force(s, y, scale=f(2.0)), spring, x, lambda v: v)
    np.testing.assert_allclose(np.asarray(got[0].k), 2.0 * np.arange(3.0) + np.sin(np.arange(3.0)), rtol=1e-15)
    # an unreadable kept trace is traced again
    monkeypatch.setattr(_traces, "trace_dir", lambda: tmp_path / _traces.TRACE_FOLDER)
    dyn, static = eqx.partition(((spring, x), {"scale": 3.0}), eqx.is_array)
    k = _traces._key("call", "force-corrupt", dyn, static)
    (tmp_path / _traces.TRACE_FOLDER).mkdir()
    _traces._file(tmp_path / _traces.TRACE_FOLDER, "force-corrupt", k).write_bytes(b"not a trace")
    got = _traces.cached_call("force-corrupt", _force, spring, x, scale=3.0)
    np.testing.assert_allclose(np.asarray(got[0].k), 3.0 * np.arange(3.0) + np.sin(np.arange(3.0)), rtol=1e-15)


def test_clear_drops_the_programs_kept_in_memory():
    spring, x = _Spring(jnp.ones(3), "s"), jnp.arange(3.0)
    _traces.cached_call("force-clear", _force, spring, x, scale=1.0)
    assert _traces._PROGRAMS and _traces._KEPT
    _traces.clear()
    assert not _traces._PROGRAMS and not _traces._KEPT
    got = _traces.cached_call("force-clear", _force, spring, x, scale=1.0)  # built again
    np.testing.assert_allclose(np.asarray(got[0].k), np.ones(3) * np.arange(3.0) + np.sin(np.arange(3.0)))


def test_eval_shape_is_kept_with_its_structure():
    spring, x = _Spring(jnp.ones(3), "s"), jnp.arange(3.0)
    got = _traces.cached_eval_shape("force-shape", _force, spring, x, scale=1.0)
    want = eqx.filter_eval_shape(_force, spring, x, scale=1.0)
    assert jax.tree_util.tree_structure(got) == jax.tree_util.tree_structure(want)
    assert [(a.shape, a.dtype) for a in jax.tree_util.tree_leaves(got)] == [
        (a.shape, a.dtype) for a in jax.tree_util.tree_leaves(want)
    ]
