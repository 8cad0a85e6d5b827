"""Model assemblies on the multibody engine."""

from ._benchmark import BENCHMARK_EIGENVALUES as BENCHMARK_EIGENVALUES
from ._benchmark import benchmark_model as benchmark_model
from ._benchmark import benchmark_parameters as benchmark_parameters
from ._sel import COORDS as COORDS
from ._sel import DEFAULT_ACTUATOR_PATH as DEFAULT_ACTUATOR_PATH
from ._sel import LOCKABLE as LOCKABLE
from ._sel import ROAD_STATES as ROAD_STATES
from ._sel import SPEEDS as SPEEDS
from ._sel import Inputs as Inputs
from ._sel import LinearTyre as LinearTyre
from ._sel import SELModel as SELModel
from ._sel import flat_road as flat_road
