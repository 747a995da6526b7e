"""Track stage: plan curvature and cant, German high-speed irregularity spectra and their samples by the
spectral representation method, with analytic s-derivatives for the contact constraints."""

from .. import _jaxconfig  # noqa: F401  (float64 before any array)
from ._geometry import Track as Track
from ._geometry import balance_speed as balance_speed
from ._geometry import unbalanced_acceleration as unbalanced_acceleration
from ._irregularity import COMPONENTS as COMPONENTS
from ._irregularity import GERMAN_SPECTRA as GERMAN_SPECTRA
from ._irregularity import Irregularity as Irregularity
from ._irregularity import IrregularityValue as IrregularityValue
from ._irregularity import german_spectrum as german_spectrum
from ._irregularity import german_spectrum_parameters as german_spectrum_parameters
from ._irregularity import irregularity_at as irregularity_at
from ._irregularity import rail_irregularities as rail_irregularities
from ._irregularity import sample_irregularity as sample_irregularity
from ._irregularity import stack_irregularities as stack_irregularities
from ._irregularity import TabulatedIrregularity as TabulatedIrregularity
from ._irregularity import tabulate_irregularity as tabulate_irregularity

__all__ = [
    "COMPONENTS",
    "GERMAN_SPECTRA",
    "Irregularity",
    "IrregularityValue",
    "Track",
    "balance_speed",
    "german_spectrum",
    "german_spectrum_parameters",
    "irregularity_at",
    "rail_irregularities",
    "sample_irregularity",
    "stack_irregularities",
    "TabulatedIrregularity",
    "tabulate_irregularity",
    "unbalanced_acceleration",
]
