"""motovg_jax: differentiable motorcycle stability analysis and variable-geometry rear
suspension design in JAX (after S. A. Evangelou, IEEE CCA 2010).

The workflow's public API is at the top level (docs/api.md): the parameter sets, the model
and its inputs, the compensator, trim, linearisation, the closed loop and its eigenvalues,
grids, root loci, mode tracking, sensitivities, uncertainty and design optimisation. The
subpackages hold the rest: ``params``, ``geometry``, ``forces``, ``control``, ``models``,
``analysis``, ``design`` (the library) and ``app`` (the command line, ``reproduce``, the
figures and the file writers).

Importing the package enables float64 (``jax_enable_x64``): every analysis in this
project is done in double precision, and the flag must be set before any array exists. It
also sets XLA's CPU flags (``motovg_jax._xla_flags``, docs/performance.md).
"""

from ._xla_flags import set_xla_cpu_flags as _set_xla_cpu_flags

_set_xla_cpu_flags()

import jax as _jax  # noqa: E402

_jax.config.update("jax_enable_x64", True)

from . import analysis as analysis  # noqa: E402
from . import control as control  # noqa: E402
from . import design as design  # noqa: E402
from . import forces as forces  # noqa: E402
from . import geometry as geometry  # noqa: E402
from . import models as models  # noqa: E402
from . import params as params  # noqa: E402
from ._cache import enable_compilation_cache as enable_compilation_cache  # noqa: E402
from .analysis import ClosedLoop as ClosedLoop  # noqa: E402
from .analysis import ForcingSpec as ForcingSpec  # noqa: E402
from .analysis import GridResult as GridResult  # noqa: E402
from .analysis import Linearisation as Linearisation  # noqa: E402
from .analysis import ModesAtTrim as ModesAtTrim  # noqa: E402
from .analysis import ModeSensitivities as ModeSensitivities  # noqa: E402
from .analysis import Trim as Trim  # noqa: E402
from .analysis import damping_ratio as damping_ratio  # noqa: E402
from .analysis import feedback as feedback  # noqa: E402
from .analysis import forced_pair as forced_pair  # noqa: E402
from .analysis import grid_modes as grid_modes  # noqa: E402
from .analysis import linearise as linearise  # noqa: E402
from .analysis import mode_eigenvalue as mode_eigenvalue  # noqa: E402
from .analysis import mode_sensitivities as mode_sensitivities  # noqa: E402
from .analysis import modes_at_trim as modes_at_trim  # noqa: E402
from .analysis import named_modes_at as named_modes_at  # noqa: E402
from .analysis import nyquist_data as nyquist_data  # noqa: E402
from .analysis import root_loci as root_loci  # noqa: E402
from .analysis import sample_parameters as sample_parameters  # noqa: E402
from .analysis import simulate as simulate  # noqa: E402
from .analysis import sweep_grid as sweep_grid  # noqa: E402
from .analysis import sweep_parameter_sets as sweep_parameter_sets  # noqa: E402
from .analysis import track_modes as track_modes  # noqa: E402
from .analysis import trim as trim  # noqa: E402
from .analysis import trim_continuation as trim_continuation  # noqa: E402
from .analysis import uncertainty as uncertainty  # noqa: E402
from .control import CompensatorParams as CompensatorParams  # noqa: E402
from .design import evaluate_design as evaluate_design  # noqa: E402
from .design import optimise as optimise  # noqa: E402
from .models import Inputs as Inputs  # noqa: E402
from .models import SELModel as SELModel  # noqa: E402
from .params import MotorcycleParams as MotorcycleParams  # noqa: E402
from .params import ParameterError as ParameterError  # noqa: E402
from .params import calibrated_parameters as calibrated_parameters  # noqa: E402
from .params import default_parameters as default_parameters  # noqa: E402
from .params import load_parameters as load_parameters  # noqa: E402
from .params import replace_values as replace_values  # noqa: E402

#: the workflow's public names (docs/api.md)
__all__ = [
    "ClosedLoop", "CompensatorParams", "ForcingSpec", "GridResult", "Inputs", "Linearisation",
    "ModeSensitivities", "ModesAtTrim", "MotorcycleParams", "ParameterError", "SELModel",
    "Trim", "analysis", "calibrated_parameters", "control", "damping_ratio",
    "default_parameters", "design", "enable_compilation_cache", "evaluate_design",
    "feedback", "forced_pair", "forces", "geometry", "grid_modes", "linearise",
    "load_parameters", "mode_eigenvalue", "mode_sensitivities", "models", "modes_at_trim",
    "named_modes_at", "nyquist_data", "optimise", "params", "replace_values", "root_loci",
    "sample_parameters", "simulate", "sweep_grid", "sweep_parameter_sets", "track_modes",
    "trim", "trim_continuation", "uncertainty",
]

__version__ = "0.1.0"


def __getattr__(name):
    """``motovg_jax.app`` on first use (it imports matplotlib; the library does not)."""
    if name == "app":
        import importlib

        return importlib.import_module(".app", __name__)
    raise AttributeError(f"module 'motovg_jax' has no attribute {name!r}")
