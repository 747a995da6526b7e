"""Time integration building blocks shared by the bridge-only and the coupled analyses.

- `StructuralTerm`: `M u'' + C u' + K u = f(t, u, v)` as a diffrax term (works with any diffrax solver);
- `GeneralizedAlpha`: fixed-step generalised-alpha / Newmark solver for such terms, as a diffrax solver.
"""

from ._structural import GeneralizedAlpha, StructuralTerm

__all__ = ["GeneralizedAlpha", "StructuralTerm"]
