"""Traced programs kept across processes.

JAX's persistent compilation cache keeps compiled programs, but every process still traces and lowers each
program before it can look it up: on the paper's case a few seconds per program and process, paid again by
every campaign worker. `cached_call(name, fn, *args, **kwargs)` is `eqx.filter_jit(fn)(*args, **kwargs)`
(arrays traced, everything else static) whose trace is exported once (`jax.export`) per static structure
and argument shapes, kept in memory and, beside a persistent compilation cache (`trace_dir`), on disk, so
that another process loads it instead of tracing; `cached_eval_shape` does the same for `jax.eval_shape`.

A trace is keyed by the program's name, the static part of its arguments (pickled), the arguments' shapes,
dtypes and weak types, the package's sources (`source_fingerprint`), the versions of JAX, jaxlib, Equinox,
Diffrax, Lineax and NumPy, float64 and the backend: anything else a trace depends on must be an argument.
Arguments whose static part cannot be pickled (a lambda, say) are traced as `eqx.filter_jit` does, in memory
only. A trace's file is `TRACE_FOLDER/NAME-KEY.pkl`; deleting the folder only costs the traces again.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import os
import pickle
import tempfile
from importlib import metadata
from pathlib import Path

import equinox as eqx
import jax
import numpy as np

#: the folder under the persistent compilation cache's where traces are kept
TRACE_FOLDER = "vbi-jax-traces"

_KEPT: dict[str, list] = {}  # key -> [the trace (exported, output structure) or shape, the folders written]
_PROGRAMS: dict[tuple, tuple] = {}  # (key, compile options) -> (the compiled program, the output's tree)


#: XLA's compile options of the package's kept programs on the CPU (`cpu_options`): its elemental emitters
#: instead of its MLIR fusion emitters compile them in about half the time and run them as fast (the paper's
#: case, one core: a shared batch of 32 in 10.8-12.6 s instead of 23.4-23.5 s, 1.00-1.03x the run time; the
#: exact path 8.0 s instead of 13.9 s, 0.93x; the vehicle linearisation 9.2 s instead of 18.4 s)
CPU_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


def cpu_options() -> dict | None:
    """`CPU_OPTIONS` on the CPU backend, None (XLA's defaults) on an accelerator."""
    return dict(CPU_OPTIONS) if jax.default_backend() == "cpu" else None


def clear() -> None:
    """Drop this process's traces and compiled programs (what `jax.clear_caches` does for JAX's own; the
    traces on disk stay)."""
    _KEPT.clear()
    _PROGRAMS.clear()


@functools.cache
def source_fingerprint(root: Path) -> str:
    """A digest of the Python sources under `root` (their paths relative to it and their bytes).

    Arguments:
        root: a package's folder.

    Returns:
        The SHA-1 digest, hexadecimal (the same files give the same digest on every machine).
    """
    digest = hashlib.sha1()
    for f in sorted(root.rglob("*.py")):
        digest.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return digest.hexdigest()


@functools.cache
def _environment() -> bytes:
    """What every trace of this process depends on besides its arguments: the sources and the versions."""
    versions = []
    for dist in ("jax", "jaxlib", "equinox", "diffrax", "lineax", "numpy"):
        try:
            versions.append(metadata.version(dist))
        except metadata.PackageNotFoundError:
            versions.append(None)
    return repr((source_fingerprint(Path(__file__).resolve().parent), versions)).encode()


def trace_dir() -> Path | None:
    """The folder of traces kept on disk: `TRACE_FOLDER` in the persistent compilation cache's folder
    (`jax_compilation_cache_dir`, a local path); None (traces in memory only) without one."""
    cache = jax.config.jax_compilation_cache_dir
    if not cache or "://" in str(cache):
        return None
    return Path(cache) / TRACE_FOLDER


def _aval(x) -> tuple:
    return tuple(np.shape(x)), np.dtype(x.dtype).str, bool(getattr(x, "weak_type", False))


def _key(kind: str, name: str, dyn, static) -> str | None:
    """The trace's key (hexadecimal), or None where the static part cannot be pickled."""
    try:
        static_bytes = pickle.dumps(static, protocol=5)
    except (pickle.PicklingError, TypeError, AttributeError):
        return None
    avals = repr([_aval(x) for x in jax.tree_util.tree_leaves(dyn)]).encode()
    digest = hashlib.sha256()
    for part in (
        kind.encode(),
        name.encode(),
        _environment(),
        repr((jax.config.jax_enable_x64, jax.default_backend())).encode(),
        static_bytes,
        avals,
    ):
        digest.update(len(part).to_bytes(8, "little") + part)
    return digest.hexdigest()


def _file(folder: Path, name: str, key: str) -> Path:
    """A trace's file: the program's name (letters, digits, `_`) and its key."""
    stem = "".join(c if c.isalnum() or c == "_" else "_" for c in name)
    return folder / f"{stem}-{key[:32]}.pkl"


def _load(name: str, key: str):
    """The trace kept on disk under `key`, or None (none kept, or unreadable: it is traced again)."""
    folder = trace_dir()
    if folder is None:
        return None
    try:
        with open(_file(folder, name, key), "rb") as f:
            return pickle.load(f)
    except Exception:  # noqa: BLE001  (a missing, partial or stale file is traced again)
        return None


def _store(name: str, key: str, value) -> None:
    """Keep `value` on disk under `key` (written whole or not at all; a failure keeps it in memory only)."""
    folder = trace_dir()
    if folder is None:
        return
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            pickle.dump(value, f, protocol=5)
        os.replace(tmp, _file(folder, name, key))
    except OSError:
        pass


def _structure(tree):
    """`tree` with its leaves as `jax.ShapeDtypeStruct` (what is pickled of a program's output)."""
    return jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(np.shape(x), x.dtype), tree)


def _export(name: str, fn, dyn, static):
    """`fn` traced at `dyn`'s shapes and exported, as a function of `dyn`'s leaves returning its output's
    leaves: (the `jax.export.Exported`, the output's structure)."""
    leaves, treedef = jax.tree_util.tree_flatten(dyn)
    box = {}

    def flat(*xs):
        args, kwargs = eqx.combine(jax.tree_util.tree_unflatten(treedef, xs), static)
        out_leaves, box["tree"] = jax.tree_util.tree_flatten(fn(*args, **kwargs))
        return out_leaves

    flat.__name__ = flat.__qualname__ = name
    avals = [jax.ShapeDtypeStruct(np.shape(x), x.dtype, weak_type=_aval(x)[2]) for x in leaves]
    exported = jax.export.export(jax.jit(flat))(*avals)
    out_avals = [jax.ShapeDtypeStruct(a.shape, a.dtype) for a in exported.out_avals]
    out = jax.tree_util.tree_unflatten(box["tree"], out_avals)
    # the reverse-mode hook is a closure (not picklable); campaigns do not differentiate these programs
    return dataclasses.replace(exported, _get_vjp=None), out


def _kept(name: str, key: str, make):
    """The trace kept under `key`: this process's (written to the trace folder if that folder lacks it), else
    the folder's, else `make()`'s (kept in both)."""
    folder = trace_dir()
    entry = _KEPT.get(key)
    if entry is None:
        value = _load(name, key)
        entry = _KEPT[key] = [make() if value is None else value, set() if value is None else {folder}]
    value, written = entry
    if folder is not None and folder not in written:
        _store(name, key, value)
        written.add(folder)
    return value


def _program(name: str, fn, args, kwargs, compiler_options):
    """(compiled program, output tree, argument leaves) of `cached_call`; None where not kept (the static
    part does not pickle)."""
    dyn, static = eqx.partition((args, kwargs), eqx.is_array)
    key = _key("call", name, dyn, static)
    if key is None:
        return None
    leaves = jax.tree_util.tree_leaves(dyn)
    try:
        exported, out = _kept(name, key, lambda: _export(name, fn, dyn, static))
    except Exception:  # noqa: BLE001  (what `jax.export` refuses is traced as filter_jit does, which re-raises
        return None  # an error of `fn` itself)
    options = dict(compiler_options or {})
    memo = (key, repr(sorted(options.items())))
    program = _PROGRAMS.get(memo)
    if program is None:

        def call(*xs):
            return exported.call(*xs)

        call.__name__ = call.__qualname__ = name  # the compiled module's name (in logs and the cache's files)
        compiled = jax.jit(call).lower(*leaves).compile(compiler_options=options)
        program = _PROGRAMS[memo] = (compiled, jax.tree_util.tree_structure(out))
    return program[0], program[1], leaves


def cached_call(name: str, fn, *args, compiler_options: dict | None = None, **kwargs):
    """`eqx.filter_jit(fn)(*args, **kwargs)`, its trace kept across processes (the module's docstring).

    Arguments:
        name: the program's name (part of the key: one name, one function).
        fn: the function (jitted or not); its arrays are traced, everything else is static.
        *args, **kwargs: its arguments.
        compiler_options: XLA compile options of the program (`jax.stages.Lowered.compile`'s).

    Returns:
        `fn`'s output. Not differentiable: differentiate `fn` itself.
    """
    program = _program(name, fn, args, kwargs, compiler_options)
    if program is None:
        return eqx.filter_jit(fn)(*args, **kwargs)
    compiled, out_tree, leaves = program
    return jax.tree_util.tree_unflatten(out_tree, compiled(*leaves))


def cached_compile(name: str, fn, *args, compiler_options: dict | None = None, **kwargs) -> None:
    """Build `cached_call`'s program for these arguments (traced or loaded, then compiled or loaded from the
    persistent compilation cache) without running it."""
    if _program(name, fn, args, kwargs, compiler_options) is None:
        eqx.filter_jit(fn).lower(*args, **kwargs).compile()


def cached_eval_shape(name: str, fn, *args, **kwargs):
    """`eqx.filter_eval_shape(fn, *args, **kwargs)`, kept across processes as `cached_call`'s traces.

    Returns:
        The output's structure, its leaves `jax.ShapeDtypeStruct`.
    """
    dyn, static = eqx.partition((args, kwargs), eqx.is_array)
    key = _key("shape", name, dyn, static)
    if key is None:
        return _structure(eqx.filter_eval_shape(fn, *args, **kwargs))
    return _kept(name, key, lambda: _structure(eqx.filter_eval_shape(fn, *args, **kwargs)))
