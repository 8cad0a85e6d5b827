"""Analysis: static balance, frequency response (trim, linearisation and simulation of the
full model come with the multibody model)."""

from ._compensator_sim import simulate_compensator as simulate_compensator
from ._freq import frequency_response as frequency_response
from ._freq import magnitude_db as magnitude_db
from ._freq import phase_deg_0_360 as phase_deg_0_360
from ._linearise import Linearisation as Linearisation
from ._linearise import linearise as linearise
from ._loci import closed_loop_matrix as closed_loop_matrix
from ._loci import da_to_yaw_rate as da_to_yaw_rate
from ._loci import phase_needed_at_mode as phase_needed_at_mode
from ._loci import select_mode as select_mode
from ._loci import speed_sweep as speed_sweep
from ._simulate import Simulation as Simulation
from ._simulate import simulate as simulate
from ._static import calibrate_rear_free_length as calibrate_rear_free_length
from ._static import rear_spring_force_for_balance as rear_spring_force_for_balance
from ._static import static_wheel_loads as static_wheel_loads
from ._sweeps import compensator_bode as compensator_bode
from ._sweeps import suspension_grid as suspension_grid
from ._trim import Trim as Trim
from ._trim import calibrate_free_length_trim as calibrate_free_length_trim
from ._trim import trim as trim
from ._trim import trim_continuation as trim_continuation
from ._validation import benchmark_bicycle_errors as benchmark_bicycle_errors
from ._validation import benchmark_table as benchmark_table
