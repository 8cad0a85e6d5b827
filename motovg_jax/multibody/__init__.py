"""The generic multibody engines: Kane's equations by autodiff (the reference) and in
closed form for a tree of one-degree-of-freedom joints (the lean engine)."""

from ._kane import body_velocities as body_velocities
from ._kane import generalised_forces as generalised_forces
from ._kane import generalised_forces_from_partials as generalised_forces_from_partials
from ._kane import kinetic_energy as kinetic_energy
from ._kane import mass_matrix_and_bias as mass_matrix_and_bias
from ._kane import mm as mm
from ._kane import momenta as momenta
from ._kane import mv as mv
from ._kane import rot_axis as rot_axis
from ._kane import rot_x as rot_x
from ._kane import rot_y as rot_y
from ._kane import rot_z as rot_z
from ._kane import rot_zxy as rot_zxy
from ._kane import vee as vee
from ._kane import world_inertias as world_inertias
from ._tree import JointTree as JointTree
from ._tree import mass_matrix_and_bias_from_partials as mass_matrix_and_bias_from_partials
from ._tree import tree_kinematics as tree_kinematics
