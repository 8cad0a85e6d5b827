"""The generic multibody engine (Kane's equations by autodiff)."""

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
