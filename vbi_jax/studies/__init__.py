"""The paper's analyses as functions: each writes CSV/PNG (and JSON) to an output folder and returns a
summary dict. Used by the `studies/` scripts and by `vbi-jax study NAME`."""

from .. import _jaxconfig  # noqa: F401  (float64 before any array)
from ._common import find_records_dir, paper_record
from ._bridge import bridge_seismic_study, modes_study
from ._coupled import PAPER_VALUES, coupled_seismic_study, critical_wheels, no_earthquake_study, wheel_name
from ._vehicle import embankment_study
from ._paths import reference_vs_production_study
from ._timing import timing_campaign_study
from ._suite import TABLE_I_RECORDS, arrival_positions_study, record_suite_study
from ._sensitivity import paper_gradient_check, sensitivity_study, speed_sweep_study

#: study name (as on the command line) -> function
STUDIES = {
    "modes": modes_study,
    "bridge-seismic": bridge_seismic_study,
    "embankment": embankment_study,
    "no-earthquake": no_earthquake_study,
    "coupled-seismic": coupled_seismic_study,
    "paths": reference_vs_production_study,
    "timing": timing_campaign_study,
    "record-suite": record_suite_study,
    "arrival-positions": arrival_positions_study,
    "sensitivity": sensitivity_study,
}

__all__ = [
    "PAPER_VALUES",
    "STUDIES",
    "TABLE_I_RECORDS",
    "critical_wheels",
    "wheel_name",
    "arrival_positions_study",
    "record_suite_study",
    "bridge_seismic_study",
    "coupled_seismic_study",
    "embankment_study",
    "find_records_dir",
    "modes_study",
    "no_earthquake_study",
    "paper_gradient_check",
    "paper_record",
    "reference_vs_production_study",
    "sensitivity_study",
    "speed_sweep_study",
    "timing_campaign_study",
]
