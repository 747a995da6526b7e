"""Time integration building blocks shared by the bridge-only and the coupled analyses.

- `StructuralTerm`: `M u'' + C u' + K u = f(t, u, v)` as a diffrax term (works with any diffrax solver);
- `GeneralizedAlpha`: fixed-step generalised-alpha / Newmark solver for such terms, as a diffrax solver;
- `ScanRungeKutta`: fixed-step explicit Runge-Kutta whose stages run in a `lax.scan` (one copy of the vector
  field in the compiled program), as a diffrax solver.
"""

from .. import _jaxconfig  # noqa: F401  (float64 before any array)
from ._structural import GeneralizedAlpha, ScanRungeKutta, StructuralTerm

__all__ = ["GeneralizedAlpha", "ScanRungeKutta", "StructuralTerm"]
