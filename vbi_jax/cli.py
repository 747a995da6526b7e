"""The `vbi-jax` command line: one verb per job, `--help` on each.

Verbs are thin: parse, call the library, print. Each lives in `vbi_jax/_verbs/<name>.py` with
`add_parser(subparsers)` and `run(args) -> int`.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import time
from pathlib import Path

from . import __version__
from ._errors import VbiInputError

# verb name -> module under vbi_jax._verbs
VERBS = {
    "record": "record",
    "records": "records",
    "modal": "modal",
    "study": "study",
    "demo": "demo",
    "verify": "verify",
    "campaign": "campaign",
    "report": "report",
    "sensitivity": "sensitivity",
    "bench": "bench",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="vbi-jax",
        description="Seismic vehicle-bridge interaction of trains on curved railway bridges (JAX).",
    )
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    for name, mod in VERBS.items():
        module = importlib.import_module(f"vbi_jax._verbs.{mod}")
        module.add_parser(sub)
    return parser


def enable_compilation_cache() -> str | None:
    """Turn on JAX's persistent compilation cache for the command line, so a second `vbi-jax` call with
    the same model shapes skips most of the compilation. Folder: `$VBI_JAX_CACHE`, or
    `~/.cache/vbi-jax/xla`; `VBI_JAX_CACHE=off` disables it. Returns the folder (None when off)."""
    where = os.environ.get("VBI_JAX_CACHE", "")
    if where.lower() in ("off", "0", "no", "false"):
        return None
    path = Path(where) if where else Path.home() / ".cache" / "vbi-jax" / "xla"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    from ._jaxconfig import use_compilation_cache  # imports JAX: not at the top (`vbi-jax --help`)

    use_compilation_cache(str(path))
    return str(path)


#: XLA flags of the command line's own process (a verb's runs, the bench's in-process figures): LLVM's -O2
#: as in the campaign's workers (`vbi_jax.campaign.WORKER_XLA_FLAGS`). The paper's production run is 1.018x
#: faster than at XLA's default -O3 with XLA's default threading (1.06x single-threaded), the same peaks to
#: 2e-11 (`benchmarks/xla_options.py`). Its threads stay XLA's default: one run uses the machine's cores
MAIN_XLA_FLAGS = "--xla_backend_optimization_level=2"


def use_main_xla_flags(verb: str | None = None) -> str | None:
    """Add `MAIN_XLA_FLAGS` to this process's XLA_FLAGS where they are not set (a level in XLA_FLAGS
    wins), before XLA starts; returns the XLA_FLAGS in force, or None when XLA had already started.

    Arguments:
        verb: the verb run; `campaign` takes the workers' flags (`vbi_jax.campaign.WORKER_XLA_FLAGS`)
            instead: XLA's flags are part of the persistent cache's key, so that a program its workers
            compiled (the steady-curving check of a cold campaign) is the one it loads, and its chunks in
            this process (one worker) run as a worker's do.
    """
    from ._jaxconfig import backends_initialised, merge_xla_flags  # imports JAX: not at the top, as above

    if backends_initialised():
        return None
    flags = MAIN_XLA_FLAGS
    if verb == "campaign":
        from ._pool import WORKER_XLA_FLAGS

        flags = WORKER_XLA_FLAGS
    os.environ["XLA_FLAGS"] = merge_xla_flags(os.environ.get("XLA_FLAGS", ""), flags)
    return os.environ["XLA_FLAGS"]


def main(argv: list[str] | None = None) -> int:
    started = time.perf_counter()  # a verb's clock (the campaign's throughput) includes its imports
    parser = build_parser()
    args = parser.parse_args(argv)
    args.started = started
    if args.verb is not None:
        use_main_xla_flags(args.verb)
        enable_compilation_cache()
    if args.version:
        print(__version__)
        return 0
    if args.verb is None:
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except VbiInputError as exc:
        print(f"vbi-jax {args.verb}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\nvbi-jax {args.verb}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `vbi-jax report DIR | head`: the reader left; end quietly
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except OSError:
            pass
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
