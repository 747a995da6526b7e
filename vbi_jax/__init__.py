"""vbi-jax: differentiable, vectorised seismic vehicle-bridge interaction in JAX.

Importing the package switches JAX to float64 (`jax_enable_x64`). The public API is re-exported here from
one subpackage per physics stage (see `docs/architecture.md`):

- `vbi_jax.ground`: accelerogram readers, three-component records and suites, synthetic ground motion,
  Fourier and response spectra;
- `vbi_jax.bridge`: bridge description, 3D frame FE assembly, modal reduction, mode shapes at contact
  points, import of external K and M, the conventional (bridge-only) seismic analysis.
"""

from . import _jaxconfig  # noqa: F401  (float64 before anything else)
from ._errors import VbiInputError

from . import ground
from .ground import *  # noqa: F401,F403
from . import bridge
from .bridge import *  # noqa: F401,F403

__version__ = "0.1.0"

__all__ = ["VbiInputError", "__version__"] + list(ground.__all__) + list(bridge.__all__)
