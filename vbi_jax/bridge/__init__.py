"""bridge stage: bridge description, 3D frame FE assembly, modal reduction, mode shapes at deck points,
import of externally assembled K and M.

Set-up (`BridgeSpec`, `assemble_bridge`, `import_bridge`) is NumPy/SciPy, run once; `ModalBridge` and
`deck_point_modes` are the JAX side used per time step. SI units: m, kg, s, N, Pa, rad.
"""

from .. import _jaxconfig  # noqa: F401  (float64 before any array)
from ._sections import DeckSection, HollowRectangle, Material, hollow_rectangle
from ._spec import AbutmentBearings, BridgeSpec, PierSpec, TrackSpec
from ._elements import frame_mass, frame_stiffness, line_mass_matrix
from ._fe import LOCAL_DOFS, BridgeModel, assemble_bridge
from ._deck import deck_interp_element
from ._modal import ModalBridge, deck_point_modes, describe_mode, modal_reduction, mode_table
from ._seismic import (
    PSI_21,
    REFERENCE_TRAFFIC_MASS_PER_LENGTH,
    SeismicResponse,
    bridge_seismic_response,
    conventional_seismic_analysis,
    direct_seismic_response,
    traffic_mass_model,
)
from ._import import (
    DOF_LABELS,
    DofMap,
    export_bridge,
    import_bridge,
    read_dof_map,
    read_harwell_boeing,
    read_matrix,
    write_dof_map,
    write_harwell_boeing,
)

__all__ = [
    "LOCAL_DOFS",
    "PSI_21",
    "REFERENCE_TRAFFIC_MASS_PER_LENGTH",
    "SeismicResponse",
    "bridge_seismic_response",
    "conventional_seismic_analysis",
    "direct_seismic_response",
    "traffic_mass_model",
    "DOF_LABELS",
    "DofMap",
    "export_bridge",
    "import_bridge",
    "read_dof_map",
    "read_harwell_boeing",
    "read_matrix",
    "write_dof_map",
    "write_harwell_boeing",
    "AbutmentBearings",
    "BridgeModel",
    "BridgeSpec",
    "DeckSection",
    "HollowRectangle",
    "Material",
    "ModalBridge",
    "PierSpec",
    "TrackSpec",
    "assemble_bridge",
    "deck_interp_element",
    "deck_point_modes",
    "describe_mode",
    "frame_mass",
    "frame_stiffness",
    "hollow_rectangle",
    "line_mass_matrix",
    "modal_reduction",
    "mode_table",
]
