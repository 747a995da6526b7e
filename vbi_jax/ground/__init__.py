"""Ground-motion stage: accelerogram readers, three-component records and suites, synthetic ground motion,
Fourier and response spectra.

- Readers detect the format from the content (PEER NGA AT2, K-NET ASCII, CSV) and return a
  `ComponentRecord` in m/s^2.
- `GroundMotion` is the three-component record (rows X longitudinal, Y lateral, Z vertical, m/s^2) that
  enters jitted code; `ground_acceleration` / `ground_velocity` / `ground_displacement` evaluate it at an
  analysis time t (s), zero before the arrival time `t_start`.
- `RecordSuite` pads several records to one length and dt for vmap.
- `survey_records` lists what a records folder holds and which records make a three-component run.
- `synthetic_ground_motion` is the embedded default input (Clough-Penzien filtered noise).
"""

from .. import _jaxconfig  # noqa: F401  (float64 before any array)
from ._readers import (
    ComponentRecord,
    detect_format,
    read_at2,
    read_csv_record,
    read_knet,
    read_record_file,
    unit_factor,
)
from ._record import GroundMotion, ground_acceleration, ground_displacement, ground_velocity
from ._suite import RecordSuite
from ._survey import format_survey, survey_record_folder, survey_records, survey_table
from ._spectra import (
    ResponseSpectrum,
    fourier_amplitude_spectrum,
    nigam_jennings_coefficients,
    response_spectrum,
)
from ._synthetic import (
    CloughPenzien,
    clough_penzien_psd,
    clough_penzien_transfer,
    jennings_envelope,
    pga_campbell_1981,
    saragoni_hart_envelope,
    stationary_clough_penzien,
    synthetic_acceleration,
    synthetic_ground_motion,
)

__all__ = [
    "ComponentRecord",
    "detect_format",
    "read_record_file",
    "read_at2",
    "read_knet",
    "read_csv_record",
    "unit_factor",
    "GroundMotion",
    "RecordSuite",
    "ground_acceleration",
    "ground_velocity",
    "ground_displacement",
    "synthetic_ground_motion",
    "synthetic_acceleration",
    "CloughPenzien",
    "clough_penzien_psd",
    "clough_penzien_transfer",
    "stationary_clough_penzien",
    "jennings_envelope",
    "saragoni_hart_envelope",
    "pga_campbell_1981",
    "fourier_amplitude_spectrum",
    "response_spectrum",
    "ResponseSpectrum",
    "nigam_jennings_coefficients",
    "format_survey",
    "survey_record_folder",
    "survey_records",
    "survey_table",
]
