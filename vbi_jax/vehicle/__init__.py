"""Vehicle stage: the 38-DOF train vehicle (car body, two bogies, four wheelsets) on a curved, canted track
in moving trajectory coordinates (paper Section 2.2), its wheel-rail contact with the normal forces as
Lagrange multipliers (Section 2.3), trains of independent vehicles, steady curving, hunting stability and the
simulation on the rigid embankment; the contact model from wheel and rail profiles (`with_profile_contact`)."""

from .. import _jaxconfig  # noqa: F401  (float64 before any array)
from . import _dofs as dofs
from ._params import VehicleParameters as VehicleParameters
from ._params import vehicle_parameters as vehicle_parameters
from ._dofs import N_DOF as N_DOF
from ._dofs import N_WHEELS as N_WHEELS
from ._dynamics import ContactForces as ContactForces
from ._dynamics import ContactKinematics as ContactKinematics
from ._dynamics import RailInput as RailInput
from ._dynamics import constrained_accelerations as constrained_accelerations
from ._dynamics import contact_constraint as contact_constraint
from ._bodies import kinetic_energy as kinetic_energy
from ._bodies import potential_energy as potential_energy
from ._dynamics import rail_on_embankment as rail_on_embankment
from ._bodies import suspension_deflections as suspension_deflections
from ._dynamics import vehicle_forces as vehicle_forces
from ._bodies import vehicle_mass_matrix as vehicle_mass_matrix
from ._bodies import body_frame_ground_acceleration as body_frame_ground_acceleration

# the building blocks of the vehicle's forces and wheel-rail constraint that the coupled solver and the
# verification cases assemble in their own way
from ._dynamics import body_forces as body_forces
from ._bodies import body_heights as body_heights
from ._bodies import body_offsets as body_offsets
from ._dynamics import contact_parts as contact_parts
from ._dynamics import kalker_nominal as kalker_nominal
from ._bodies import poses as poses
from ._bodies import sprung_body_inertia as sprung_body_inertia
from ._bodies import suspension_springs as suspension_springs
from ._dynamics import tangential_forces as tangential_forces
from ._dynamics import tangential_wheel_forces as tangential_wheel_forces
from ._kinematics import frame_curvatures as frame_curvatures
from ._kinematics import global_to_frame as global_to_frame
from ._kinematics import relative_frame as relative_frame
from ._linear import ContactAlgebra as ContactAlgebra
from ._linear import LinearVehicle as LinearVehicle
from ._linear import contact_algebra as contact_algebra
from ._linear import linear_body_forces as linear_body_forces
from ._linear import linear_vehicle_zeros as linear_vehicle_zeros
from ._linear import linearise_vehicle as linearise_vehicle
from ._linear import linearised_steady_curving as linearised_steady_curving
from ._linear import steady_state_linear as steady_state_linear
from ._linear import wheelset_product as wheelset_product
from ._profile_contact import ProfileContact as ProfileContact
from ._profile_contact import ProfileTangentialForces as ProfileTangentialForces
from ._profile_contact import profile_contact as profile_contact
from ._profile_contact import profile_contact_parts as profile_contact_parts
from ._profile_contact import profile_tangential_wheel_forces as profile_tangential_wheel_forces
from ._profile_contact import with_profile_contact as with_profile_contact
from ._embankment import embankment_summary as embankment_summary
from ._embankment import simulate_embankment as simulate_embankment
from ._embankment import summarise as summarise
from ._train import Train as Train
from ._train import bogie_lateral_forces as bogie_lateral_forces
from ._train import critical_hunting_speed as critical_hunting_speed
from ._train import max_growth_rate as max_growth_rate
from ._train import state_derivative as state_derivative
from ._train import steady_contact_forces as steady_contact_forces
from ._train import steady_state as steady_state
from ._train import vehicle_arc_lengths as vehicle_arc_lengths
from ._train import wheel_arc_lengths as wheel_arc_lengths

__all__ = [
    "ContactAlgebra",
    "contact_algebra",
    "N_DOF",
    "N_WHEELS",
    "ContactForces",
    "ContactKinematics",
    "LinearVehicle",
    "ProfileContact",
    "ProfileTangentialForces",
    "RailInput",
    "Train",
    "VehicleParameters",
    "body_frame_ground_acceleration",
    "bogie_lateral_forces",
    "constrained_accelerations",
    "dofs",
    "contact_constraint",
    "critical_hunting_speed",
    "embankment_summary",
    "kinetic_energy",
    "linear_body_forces",
    "linear_vehicle_zeros",
    "linearise_vehicle",
    "linearised_steady_curving",
    "max_growth_rate",
    "potential_energy",
    "rail_on_embankment",
    "simulate_embankment",
    "state_derivative",
    "steady_contact_forces",
    "steady_state",
    "steady_state_linear",
    "summarise",
    "suspension_deflections",
    "vehicle_arc_lengths",
    "vehicle_forces",
    "vehicle_mass_matrix",
    "vehicle_parameters",
    "wheel_arc_lengths",
    "with_profile_contact",
    "profile_contact",
    "profile_contact_parts",
    "profile_tangential_wheel_forces",
    "body_forces",
    "body_heights",
    "body_offsets",
    "contact_parts",
    "kalker_nominal",
    "poses",
    "sprung_body_inertia",
    "suspension_springs",
    "tangential_forces",
    "tangential_wheel_forces",
    "frame_curvatures",
    "global_to_frame",
    "relative_frame",
]
