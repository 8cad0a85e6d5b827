"""Control: the displacement compensator K(s) with anti-windup (eqs 8-9, Fig. 8), and the
same structure fed by a blend of measured rates."""

from ._blended import BLEND_MEASURED as BLEND_MEASURED
from ._blended import BlendedCompensator as BlendedCompensator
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
from ._trim_loops import TrimLoops as TrimLoops
