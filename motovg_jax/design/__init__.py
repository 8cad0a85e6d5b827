"""Differentiable design optimisation of the compensator and the variable-geometry
mechanism (issue 6; docs/design.md)."""

from ._landscape import continue_spec, da0_line, kc_omega_landscape
from ._objective import (
                         BOUNDS,
                         COMPENSATOR_VARS,
                         DESIGN_VARS,
                         GEOMETRY_VARS,
                         OUTPUT_NAMES,
                         PAPER_DESIGN,
                         ForcingSpec,
                         GridSpec,
                         LossConfig,
                         actuator_proxies,
                         apply_design,
                         bounds_arrays,
                         check_design,
                         constraint_values,
                         design_dict,
                         design_loss,
                         design_vector,
                         grid_loss_and_gradient,
                         grid_outputs,
                         grid_outputs_and_jacobian,
                         plant_directions,
                         point_outputs,
                         soft_min,
                         spec_at_points,
                         spec_from_grid,
                         weighted_mean,
)
from ._optimise import (
                         DesignEvaluation,
                         evaluate_design,
                         history_to_json,
                         make_config,
                         optimise,
                         random_designs,
)
from ._study import (
                         OPT_SPEED_INDEX,
                         ROLLS_DEG,
                         STUDIES,
                         VERIFY_SPEEDS_M_S,
                         continuation_of,
                         design_loci,
                         loci_metrics,
                         run_landscape,
                         run_study,
                         setup_problem,
)

__all__ = [
    "OPT_SPEED_INDEX", "ROLLS_DEG", "STUDIES", "VERIFY_SPEEDS_M_S", "continuation_of",
    "continue_spec", "da0_line", "design_loci",
    "kc_omega_landscape", "loci_metrics", "run_landscape", "run_study", "setup_problem",
    "BOUNDS", "COMPENSATOR_VARS", "DESIGN_VARS", "GEOMETRY_VARS", "OUTPUT_NAMES",
    "PAPER_DESIGN", "DesignEvaluation", "ForcingSpec", "GridSpec", "LossConfig",
    "actuator_proxies", "apply_design", "bounds_arrays", "check_design", "constraint_values",
    "design_dict", "design_loss", "design_vector", "evaluate_design",
    "grid_loss_and_gradient", "grid_outputs", "grid_outputs_and_jacobian",
    "history_to_json", "make_config",
    "optimise", "plant_directions", "point_outputs", "random_designs", "soft_min", "spec_at_points",
    "spec_from_grid",
    "weighted_mean",
]
