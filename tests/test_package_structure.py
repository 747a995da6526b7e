"""The package's import rule, checked on the source with `ast` (no JAX, no import of the package).

A module of a subpackage of `vbi_jax` (bridge, campaign, contact, coupled, ground, integrate, metrics,
sensitivity, studies, track, vehicle, verify, _verbs) imports another subpackage only through that
subpackage's public `__init__`:

- `from ..coupled import simulate` is fine; `from ..coupled._simulate import simulate` (a private module)
  and `from ..coupled import _start` (a private name) are not; `import vbi_jax.coupled._step` is not either;
- inside its own subpackage a module imports anything (`from ._step import _vector_field`);
- the top-level infrastructure modules (`_errors`, `_constants`, `_jaxconfig`, `_json`, `_pool`, `_progress`,
  `_status`, `_traces`) are shared by every subpackage: they may be imported from anywhere, but only their public names
  (`from .._errors import VbiInputError`, `from .. import _jaxconfig`);
- no private attribute is read through a name imported from another subpackage (`coupled._simulate`,
  `dofs._body_axis`); dunder attributes (`__wrapped__`) are not private in this sense.

The top-level modules (`cli.py`, `__init__.py`, ...) follow the same rule, except `internal.py`: it re-exports
the coupled solver's building blocks from their private modules, so that the other subpackages drive them
through `vbi_jax.internal` (`from ..internal import Run`).
Imports by name at run time (`importlib.import_module("vbi_jax._verbs.demo")` in `cli.py`) are not seen.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = "vbi_jax"
ROOT = Path(__file__).resolve().parents[1] / PACKAGE
#: top-level private modules shared by every subpackage (public names only)
INFRASTRUCTURE = {"_errors", "_constants", "_jaxconfig", "_json", "_pool", "_progress", "_status", "_traces"}
#: files (relative to the package) the rule does not apply to, with the reason in the module docstring
EXEMPT = {"internal.py"}


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _module_of(rel: Path) -> tuple[str, ...]:
    """The dotted module of a file relative to the package's parent, as parts."""
    parts = rel.with_suffix("").parts
    return parts[:-1] if parts[-1] == "__init__" else parts


def _target(node: ast.ImportFrom, module: tuple[str, ...], is_init: bool) -> tuple[str, ...]:
    if not node.level:
        return tuple(node.module.split(".")) if node.module else ()
    package = module if is_init else module[:-1]
    base = package[: len(package) - node.level + 1]
    return base + (tuple(node.module.split(".")) if node.module else ())


def import_violations(source: str, rel: Path) -> list[str]:
    """'file:line: what' for each import in `source` (the file `rel`, e.g. vbi_jax/campaign/_chunks.py) that
    breaks the rule of the module docstring."""
    module = _module_of(rel)
    own = module[1] if len(rel.parts) > 2 else None  # the subpackage, None for a top-level module
    out: list[str] = []
    foreign: set[str] = set()  # names bound to something imported from another subpackage

    def check(target: tuple[str, ...], names: list[str], line: int, text: str) -> bool:
        """Record the violations of one import; True when it reaches into another subpackage."""
        if not target or target[0] != PACKAGE:
            return False
        if len(target) >= 2 and target[1] == own:
            return False
        bad = []
        if len(target) == 1:  # from vbi_jax import ...: public names and the infrastructure modules
            bad = [n for n in names if _private(n) and n not in INFRASTRUCTURE]
        elif len(target) > 2 or (_private(target[1]) and target[1] not in INFRASTRUCTURE):
            bad = [".".join(target) + " (a private module)"]
        else:
            bad = [n for n in names if _private(n)]
        out.extend(f"{rel}:{line}: {text} imports {b}" for b in bad)
        return True

    for node in ast.walk(ast.parse(source, filename=str(rel))):
        if isinstance(node, ast.ImportFrom):
            names = [a.name for a in node.names]
            target = _target(node, module, rel.name == "__init__.py")
            text = f"from {'.' * node.level}{node.module or ''} import {', '.join(names)}"
            if check(target, names, node.lineno, text) and not (len(target) >= 2 and target[1] in INFRASTRUCTURE):
                foreign.update(a.asname or a.name for a in node.names)
        elif isinstance(node, ast.Import):
            for a in node.names:
                target = tuple(a.name.split("."))
                if check(target, [], node.lineno, f"import {a.name}") and a.asname:
                    foreign.add(a.asname)
    for node in ast.walk(ast.parse(source)):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in foreign
            and _private(node.attr)
        ):
            out.append(f"{rel}:{node.lineno}: reads {node.value.id}.{node.attr}")
    return out


def _files():
    return sorted(p for p in ROOT.rglob("*.py") if str(p.relative_to(ROOT)) not in EXEMPT)


def test_the_rule_is_checked_on_every_module():
    files = _files()
    # every subpackage is seen (a wrong ROOT or glob would make the next test pass vacuously)
    subpackages = {p.relative_to(ROOT).parts[0] for p in files if len(p.relative_to(ROOT).parts) > 1}
    assert {"bridge", "campaign", "coupled", "sensitivity", "vehicle", "verify", "_verbs"} <= subpackages
    assert len(files) > 60


def test_subpackages_import_each_other_only_through_their_public_init():
    violations = []
    for path in _files():
        violations += import_violations(path.read_text(encoding="utf-8"), path.relative_to(ROOT.parent))
    assert not violations, "imports past another subpackage's public __init__:\n" + "\n".join(violations)


def test_the_checker_finds_what_it_should():
    rel = Path("vbi_jax/campaign/_chunks.py")
    bad = {
        "from ..coupled._simulate import simulate": 1,  # a private module
        "from ..coupled import _start, simulate": 1,  # a private name
        "import vbi_jax.coupled._step": 1,
        "from vbi_jax.coupled._simulate import _a, _b": 1,  # one private module, reported once
        "def f():\n    from ..vehicle._dofs import SIDE_SIGN": 1,  # a function-local import
        "from .. import _verbs": 1,
        "from .._errors import _private_helper": 1,
        "from .. import coupled\ncoupled._simulate": 1,  # a private attribute of an imported subpackage
        "from ..vehicle import dofs\ndofs._body_axis": 1,
    }
    good = [
        "from ..coupled import simulate, vehicle_linearisation",
        "from ._stats import _private_helper",  # its own subpackage
        "from . import _stats",
        "from .. import _jaxconfig",
        "from .._errors import VbiInputError",
        "from ..vehicle import dofs\ndofs.SIDE_SIGN",
        "from ..coupled import simulate\nsimulate.__wrapped__",
        "import numpy as np\nnp._private",
    ]
    for src, n in bad.items():
        found = import_violations(src, rel)
        assert len(found) == n, (src, found)
        assert found[0].startswith(f"{rel}:"), found
    for src in good:
        assert import_violations(src, rel) == [], src
    # a relative import from a subpackage's `__init__` resolves from the package itself
    assert import_violations("from ._simulate import _start", Path("vbi_jax/coupled/__init__.py")) == []
    assert import_violations("from .coupled._simulate import x", Path("vbi_jax/cli.py")) != []
