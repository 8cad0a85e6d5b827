"""Analysis of the machine: static balance, trim, linearisation, the closed loop and its
eigenvalues (one pipeline, one derivative rule), grids and root loci, mode naming and
tracking, frequency responses, sensitivities, uncertainty, simulation and the road-forced
runs."""

from ..params import DEFAULT_FIXED as DEFAULT_FIXED  # noqa: E402
from ..params import ParameterSamples as ParameterSamples  # noqa: E402
from ..params import sample_parameters as sample_parameters  # noqa: E402
from ._bdf import MAX_STEPS as MAX_STEPS
from ._bdf import STEP_TOO_SMALL as STEP_TOO_SMALL
from ._bdf import SUCCESS as SUCCESS
from ._bdf import BDFStats as BDFStats
from ._bdf import bdf_solve as bdf_solve
from ._compensator_sim import simulate_compensator as simulate_compensator
from ._forced import actuator_metrics as actuator_metrics
from ._forced import decay_time as decay_time
from ._forced import forced_pair as forced_pair
from ._forced import forced_simulation as forced_simulation
from ._forced import near_limit as near_limit
from ._forced import sine_road as sine_road
from ._forced import time_near_limit as time_near_limit
from ._forced import transient_objectives as transient_objectives
from ._forced import weave_band_decay_rate as weave_band_decay_rate
from ._forced import window_decay_rate as window_decay_rate
from ._freq import frequency_response as frequency_response
from ._freq import magnitude_db as magnitude_db
from ._freq import phase_deg_0_360 as phase_deg_0_360
from ._grid import GridResult as GridResult
from ._grid import loci_data as loci_data
from ._grid import root_loci as root_loci
from ._grid import stack_models as stack_models
from ._grid import sweep_grid as sweep_grid
from ._grid import sweep_parameter_sets as sweep_parameter_sets
from ._line import point_line as point_line
from ._linearise import INPUT_NAMES as INPUT_NAMES
from ._linearise import Linearisation as Linearisation
from ._linearise import linearise as linearise
from ._loci import nyquist_data as nyquist_data
from ._loci import nyquist_frequencies as nyquist_frequencies
from ._loci import phase_needed_at_mode as phase_needed_at_mode
from ._loop import ClosedLoop as ClosedLoop
from ._loop import PlantMatrices as PlantMatrices
from ._loop import closed_loop_matrix as closed_loop_matrix
from ._loop import compensator_state_space as compensator_state_space
from ._loop import da_to_yaw_rate as da_to_yaw_rate
from ._loop import feedback as feedback
from ._modes import SHAPE_CHECKS as SHAPE_CHECKS
from ._modes import TEMPLATES as TEMPLATES
from ._modes import check_mode_names as check_mode_names
from ._modes import control_effect as control_effect
from ._modes import grid_modes as grid_modes
from ._modes import identify_modes as identify_modes
from ._modes import lateral_shares as lateral_shares
from ._modes import mode_summary as mode_summary
from ._modes import participation_vectors as participation_vectors
from ._modes import track_modes as track_modes
from ._pipeline import DISTANCE_STATES as DISTANCE_STATES
from ._pipeline import TRIM_TOL as TRIM_TOL
from ._pipeline import ForcingSpec as ForcingSpec
from ._pipeline import ModesAtTrim as ModesAtTrim
from ._pipeline import compensator_dominant as compensator_dominant
from ._pipeline import compensator_shares as compensator_shares
from ._pipeline import damping_ratio as damping_ratio
from ._pipeline import mode_eigenvalue as mode_eigenvalue
from ._pipeline import modes_at_trim as modes_at_trim
from ._pipeline import nearest as nearest
from ._pipeline import operating_point as operating_point
from ._pipeline import road_input as road_input
from ._rosenbrock import ROS34PW2 as ROS34PW2
from ._sensitivity import QUANTITIES as QUANTITIES
from ._sensitivity import ModeSensitivities as ModeSensitivities
from ._sensitivity import mode_sensitivities as mode_sensitivities
from ._sensitivity import named_modes_at as named_modes_at
from ._sensitivity import rank_sensitivities as rank_sensitivities
from ._simulate import Simulation as Simulation
from ._simulate import simulate as simulate
from ._static import calibrate_rear_free_length as calibrate_rear_free_length
from ._static import rear_spring_force_for_balance as rear_spring_force_for_balance
from ._static import static_wheel_loads as static_wheel_loads
from ._sweeps import compensator_bode as compensator_bode
from ._sweeps import suspension_grid as suspension_grid
from ._trim import Trim as Trim
from ._trim import calibrate_free_length_trim as calibrate_free_length_trim
from ._trim import feedforward_drive_torque as feedforward_drive_torque
from ._trim import initial_guess as initial_guess
from ._trim import trim as trim
from ._trim import trim_continuation as trim_continuation
from ._trim import trim_unknowns as trim_unknowns
from ._trim_sim import trim_by_simulation as trim_by_simulation
from ._uncertainty import first_order_variance as first_order_variance  # noqa: E402
from ._uncertainty import sampled_models as sampled_models  # noqa: E402
from ._uncertainty import uncertainty as uncertainty  # noqa: E402
from ._validation import benchmark_bicycle_errors as benchmark_bicycle_errors
from ._validation import benchmark_table as benchmark_table
