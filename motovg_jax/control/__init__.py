"""Control: the displacement compensator K(s) with anti-windup (eqs 8-9, Fig. 8), and the
same structure fed by a blend of measured rates or scheduled on the measured speed and
roll."""

from ._blended import BLEND_MEASURED as BLEND_MEASURED
from ._blended import BlendedCompensator as BlendedCompensator
from ._blended import block_at as block_at
from ._blended import compensator_drive as compensator_drive
from ._blended import measurement_sign as measurement_sign
from ._compensator import COMPENSATOR_STATE_NAMES as COMPENSATOR_STATE_NAMES
from ._compensator import YAW_RATE_SIGN as YAW_RATE_SIGN
from ._compensator import CompensatorOutputs as CompensatorOutputs
from ._compensator import CompensatorParams as CompensatorParams
from ._compensator import compensator_equilibrium as compensator_equilibrium
from ._compensator import compensator_frequency_response as compensator_frequency_response
from ._compensator import compensator_init as compensator_init
from ._compensator import compensator_outputs as compensator_outputs
from ._compensator import compensator_vector_field as compensator_vector_field
from ._compensator import linear_compensator_ss as linear_compensator_ss
from ._compensator import linearise_compensator as linearise_compensator
from ._compensator import smooth_saturation as smooth_saturation
from ._compensator import smooth_saturation_eq9 as smooth_saturation_eq9
from ._scheduled import SCHEDULE_DEGREES as SCHEDULE_DEGREES
from ._scheduled import SCHEDULE_ROLL_RANGE_RAD as SCHEDULE_ROLL_RANGE_RAD
from ._scheduled import SCHEDULE_SPEED_RANGE_M_S as SCHEDULE_SPEED_RANGE_M_S
from ._scheduled import SCHEDULE_STATES as SCHEDULE_STATES
from ._scheduled import SCHEDULED_PARAMS as SCHEDULED_PARAMS
from ._scheduled import LocalSchedule as LocalSchedule
from ._scheduled import Schedule as Schedule
from ._scheduled import ScheduledCompensator as ScheduledCompensator
from ._scheduled import bernstein as bernstein
from ._scheduled import compensator_at as compensator_at
from ._scheduled import offset_at as offset_at
from ._trim_loops import TrimLoops as TrimLoops
