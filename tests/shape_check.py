"""The type checker of the test run (installed by conftest.py): the package's jaxtyping array annotations
(`Float[Array, "n 38"]`, also inside `X | None` or `tuple[...]`) checked by beartype, shapes consistent within
each call; every other annotation is left unchecked.

Why not beartype over everything: the code annotates scalars as `float` where a JAX tracer or a NumPy scalar
arrives by design (under jit, vmap, grad), and those hints document units, not types. The array annotations
state shapes, which is what the tests should hold the code to. Under `jax.jit` and `jax.vmap` the check runs
at trace time, on the (per-example) shapes the function sees.
"""

from __future__ import annotations

import typing

import beartype
from jaxtyping import AbstractArray

_CONF = beartype.BeartypeConf(is_pep484_tower=True)  # an int where a float is annotated (in a tuple, say)


def _has_array(hint) -> bool:
    if isinstance(hint, type) and issubclass(hint, AbstractArray):
        return True
    return any(_has_array(a) for a in typing.get_args(hint))


def check_shapes(fn):
    """beartype over `fn`'s array annotations only. `fn` is the signature-only function jaxtyping builds
    for the check (its annotations already resolved), so rewriting them changes nothing of the package."""
    annotations = getattr(fn, "__annotations__", None)
    if not annotations:
        return fn
    kept = {k: v for k, v in annotations.items() if not isinstance(v, str) and _has_array(v)}
    if not kept:
        return fn
    fn.__annotations__ = kept
    return beartype.beartype(fn, conf=_CONF)
