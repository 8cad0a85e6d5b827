"""Parameters: typed records, the shipped GSX-R1000 file, loading, validation, provenance."""

from ._load import PARAMETER_KEYS as PARAMETER_KEYS
from ._load import ParameterError as ParameterError
from ._load import build_parameters as build_parameters
from ._load import default_parameter_file as default_parameter_file
from ._load import default_parameters as default_parameters
from ._load import load_parameters as load_parameters
from ._load import parameter_provenance as parameter_provenance
from ._load import parameter_values as parameter_values
from ._load import read_parameter_file as read_parameter_file
from ._load import replace_values as replace_values
from ._records import BODY_COM_POINT as BODY_COM_POINT
from ._records import BODY_NAMES as BODY_NAMES
from ._records import MF_NAMES as MF_NAMES
from ._records import POINT_NAMES as POINT_NAMES
from ._records import AeroParams as AeroParams
from ._records import Bodies as Bodies
from ._records import ForkParams as ForkParams
from ._records import Geometry as Geometry
from ._records import JointParams as JointParams
from ._records import MotorcycleParams as MotorcycleParams
from ._records import Points as Points
from ._records import RearUnitParams as RearUnitParams
from ._records import RigidBody as RigidBody
from ._records import SteeringDamperParams as SteeringDamperParams
from ._records import TyreParams as TyreParams
