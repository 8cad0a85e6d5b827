"""motovg_jax: differentiable motorcycle stability analysis and variable-geometry rear
suspension design in JAX (after S. A. Evangelou, IEEE CCA 2010).

Importing the package enables float64 (``jax_enable_x64``): every analysis in this
project is done in double precision, and the flag must be set before any array exists. It
also adds ``--xla_cpu_use_fusion_emitters=false`` to ``$XLA_FLAGS`` (see
``motovg_jax._xla_flags``: 4x fewer memory mappings per compiled program, and large
programs load from the persistent cache instead of crashing).
"""

from ._xla_flags import set_xla_cpu_flags as _set_xla_cpu_flags

_set_xla_cpu_flags()

import jax as _jax  # noqa: E402

_jax.config.update("jax_enable_x64", True)

from . import control as control  # noqa: E402
from . import forces as forces  # noqa: E402
from . import geometry as geometry  # noqa: E402
from . import params as params  # noqa: E402
from ._cache import enable_compilation_cache as enable_compilation_cache  # noqa: E402
from .analysis import calibrate_rear_free_length as calibrate_rear_free_length  # noqa: E402
from .analysis import frequency_response as frequency_response  # noqa: E402
from .analysis import static_wheel_loads as static_wheel_loads  # noqa: E402
from .control import CompensatorParams as CompensatorParams  # noqa: E402
from .control import compensator_frequency_response as compensator_frequency_response  # noqa: E402
from .control import compensator_init as compensator_init  # noqa: E402
from .control import compensator_outputs as compensator_outputs  # noqa: E402
from .control import compensator_vector_field as compensator_vector_field  # noqa: E402
from .control import linear_compensator_ss as linear_compensator_ss  # noqa: E402
from .control import linearise_compensator as linearise_compensator  # noqa: E402
from .control import smooth_saturation as smooth_saturation  # noqa: E402
from .forces import actuator_force_static as actuator_force_static  # noqa: E402
from .forces import rear_unit_force as rear_unit_force  # noqa: E402
from .forces import suspension_moment as suspension_moment  # noqa: E402
from .geometry import LinkagePoints as LinkagePoints  # noqa: E402
from .geometry import leverage_ratio as leverage_ratio  # noqa: E402
from .geometry import linkage_closure_residual as linkage_closure_residual  # noqa: E402
from .geometry import spring_length as spring_length  # noqa: E402
from .geometry import spring_length_l0 as spring_length_l0  # noqa: E402
from .geometry import swingarm_angle_nominal as swingarm_angle_nominal  # noqa: E402
from .params import MotorcycleParams as MotorcycleParams  # noqa: E402
from .params import ParameterError as ParameterError  # noqa: E402
from .params import calibrated_parameters as calibrated_parameters  # noqa: E402
from .params import default_parameters as default_parameters  # noqa: E402
from .params import load_parameters as load_parameters  # noqa: E402
from .params import replace_values as replace_values  # noqa: E402

__version__ = "0.1.0"
