"""vbi-jax: differentiable, vectorised seismic vehicle-bridge interaction in JAX.

Importing the package switches JAX to float64 (`jax_enable_x64`). The public API is re-exported here from
one subpackage per physics stage (see `docs/architecture.md`):

- `vbi_jax.ground`: accelerogram readers, three-component records and suites, synthetic ground motion,
  Fourier and response spectra;
- `vbi_jax.bridge`: bridge description, 3D frame FE assembly, modal reduction, mode shapes at contact
  points, import of external K and M, the conventional (bridge-only) seismic analysis;
- `vbi_jax.integrate`: `StructuralTerm` and the `GeneralizedAlpha` diffrax solver;
- `vbi_jax.track`, `vbi_jax.contact`, `vbi_jax.metrics`: curve, cant and irregularities; Hertz, Kalker,
  Shen-Hedrick-Elkins creep and flange contact; safety and comfort metrics and smooth aggregates;
- `vbi_jax.vehicle`: the 38-DOF vehicle in trajectory coordinates, its wheel-rail constraint, trains;
- `vbi_jax.coupled`: the coupled train-bridge-earthquake solver (production and reference paths);
- `vbi_jax.scenario`: the configuration files' keys and typed sections, the scenario tables (grids,
  samples, files, validation), and a scenario's inputs (coupled system and ground motion) from a row;
- `vbi_jax.campaign`: the campaign runs, the resumable Parquet results store, exceedance statistics and
  fragility fits;
- `vbi_jax.sensitivity`: smooth (KS) response measures and their gradients with respect to speed, damping
  and any scalar model input (forward or reverse mode), smoothed exceedance probabilities;
- `vbi_jax.verify`: the verification cases (`vbi-jax verify`); `vbi_jax.studies`: the paper's analyses.
"""

from ._constants import GRAVITY as GRAVITY
from ._errors import VbiInputError as VbiInputError
from ._status import Status as Status
from ._status import status_text as status_text

__version__ = "0.1.0"

# Subpackages load on first use (module `__getattr__`), so that `vbi-jax --help` and `import vbi_jax` do not
# import JAX; each subpackage imports `_jaxconfig` (float64) before anything else.
_SUBPACKAGES = (
    "ground",
    "bridge",
    "integrate",
    "track",
    "contact",
    "metrics",
    "vehicle",
    "coupled",
    "verify",
    "scenario",
    "campaign",
    "sensitivity",
    "studies",
)
#: the subpackages whose public names are re-exported here, in the order a name is looked up
_REEXPORTED = ("ground", "bridge", "integrate", "track", "contact", "metrics", "vehicle", "coupled")


def _subpackage(name: str):
    import importlib

    return importlib.import_module(f"{__name__}.{name}")


def __getattr__(name: str):
    import importlib.util

    if name in _SUBPACKAGES or (not name.startswith("__") and importlib.util.find_spec(f"{__name__}.{name}")):
        return _subpackage(name)  # `from vbi_jax import cli` asks here before it imports the module
    if name == "__all__":
        names = ["GRAVITY", "Status", "VbiInputError", "__version__", "status_text"]
        for sub in _REEXPORTED:
            names += list(_subpackage(sub).__all__)
        globals()["__all__"] = names
        return names
    if not name.startswith("__"):
        for sub in _REEXPORTED:
            mod = _subpackage(sub)
            if name in mod.__all__:
                value = getattr(mod, name)
                globals()[name] = value
                return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_SUBPACKAGES) | set(__getattr__("__all__")))
