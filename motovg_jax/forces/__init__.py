"""Force elements: the variable-geometry rear spring/damper unit (eqs 5-7)."""

from ._rear_unit import ACTUATOR_PATHS as ACTUATOR_PATHS
from ._rear_unit import RearSuspensionState as RearSuspensionState
from ._rear_unit import actuator_force_static as actuator_force_static
from ._rear_unit import damper_coupling_of as damper_coupling_of
from ._rear_unit import rear_suspension as rear_suspension
from ._rear_unit import rear_unit_force as rear_unit_force
from ._rear_unit import suspension_moment as suspension_moment
from ._tyre import mf_mc as mf_mc
from ._tyre import normal_force as normal_force
from ._tyre import relaxation_length as relaxation_length
from ._tyre import softplus as softplus
