"""Geometry: rear-linkage kinematics and the variable-geometry spring length (eqs 1-4)."""

from ._contact import torus_contact as torus_contact
from ._linkage import LinkagePoints as LinkagePoints
from ._linkage import dl0_dtheta as dl0_dtheta
from ._linkage import dl_dda as dl_dda
from ._linkage import leverage_ratio as leverage_ratio
from ._linkage import linkage_assembly_margin as linkage_assembly_margin
from ._linkage import linkage_closure_residual as linkage_closure_residual
from ._linkage import linkage_positions as linkage_positions
from ._linkage import spring_length as spring_length
from ._linkage import spring_length_l0 as spring_length_l0
from ._linkage import swingarm_angle_nominal as swingarm_angle_nominal
from ._linkage import swingarm_point as swingarm_point
