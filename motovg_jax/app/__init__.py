"""The application on top of the library: the ``motovg`` command, ``motovg reproduce``,
the design studies with their files, the figures and the strict-JSON, atomic file writers.
Nothing in the library below it (params, geometry, forces, control, models, analysis,
design) plots or writes result files."""

from . import io as io
from . import plots as plots
from .io import dumps as dumps
from .io import save_parameters as save_parameters
from .io import write_json as write_json
from .reproduce import reproduce as reproduce
from .studies import history_to_json as history_to_json
from .studies import run_front as run_front
from .studies import run_landscape as run_landscape
from .studies import run_robust_study as run_robust_study
from .studies import run_study as run_study
