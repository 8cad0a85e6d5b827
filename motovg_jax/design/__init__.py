"""Differentiable design optimisation of the compensator and the variable-geometry
mechanism (docs/design.md)."""

from ..analysis import ForcingSpec
from ._drivers import (
    grid_loss_and_gradient,
    grid_outputs,
    grid_outputs_and_jacobian,
    plant_directions,
)
from ._file import DesignFile, read_design_file
from ._front import FrontPoint, demand_cfg, demand_front
from ._landscape import continue_spec, da0_line, kc_omega_landscape
from ._loss import (
    ACTUATOR_LIMITS,
    LossConfig,
    constraint_values,
    design_loss,
    soft_min,
    weighted_mean,
)
from ._minimax import design_kkt_residual, optimise_minimax, vector_space
from ._optimise import (
    CONVERGED_REASONS,
    FEASIBILITY_TOL,
    OPTIMISE_METHODS,
    STOP_REASONS,
    DesignEvaluation,
    ProblemSet,
    RobustEvaluation,
    StartResult,
    StopRule,
    best_start,
    convergence,
    evaluate_design,
    make_config,
    optimise,
    optimise_starts,
    project_to_box,
    projected_gradient_norm,
    random_designs,
    start_designs,
)
from ._point import COMPENSATOR_MODES, OUTPUT_NAMES, point_outputs
from ._problem import SLSQP, Adam, DesignProblem
from ._reference import (
    REFERENCE_OFFSETS_M,
    REFERENCE_Q,
    REFERENCE_RHO,
    FullStateReference,
    full_state_reference,
)
from ._robust import (
    REFERENCE_RULES,
    RobustReport,
    continue_to_model,
    mode_names_along,
    per_set_config,
    robust_report,
    robust_sets,
    sample_models,
)
from ._scheduled import LOCAL_VARS, SCHEDULED_FAMILY, ScheduledFamily
from ._spec import GridSpec, spec_at_points, spec_from_grid
from ._studies import (
    COMPENSATOR_SHARE,
    DEFAULT_GRID,
    OPT_SPEED_INDEX,
    QUICK_GRID,
    ROLLS_DEG,
    STUDIES,
    VERIFY_SPEEDS_M_S,
    StudyGrid,
    compensator_mode_damping,
    continuation_of,
    design_loci,
    forced_metrics,
    forced_window_peaks,
    loci_metrics,
    setup_problem,
)
from ._transient import (
    TRANSIENT_NAMES,
    TransientObjective,
    named_values,
    paper_limits,
    transient_values,
)
from ._variables import (
    BLEND_VARS,
    BLENDED_FAMILY,
    BOUNDS,
    COMPENSATOR_VARS,
    DESIGN_VARS,
    FAMILIES,
    GEOMETRY_FAMILY,
    GEOMETRY_VARS,
    KS_FAMILY,
    NO_CONTROL_DESIGN,
    PAPER_DESIGN,
    DesignVariables,
    Family,
    apply_design,
    bounds_arrays,
    check_design,
    design_compensator,
    design_dict,
    design_vector,
)

__all__ = [
    "BLENDED_FAMILY", "FAMILIES", "GEOMETRY_FAMILY", "KS_FAMILY", "SLSQP", "Adam",
    "DesignProblem", "Family", "TRANSIENT_NAMES", "TransientObjective", "named_values",
    "paper_limits", "transient_values", "LOCAL_VARS", "SCHEDULED_FAMILY", "ScheduledFamily",
    "vector_space", "COMPENSATOR_SHARE", "compensator_mode_damping",
    "DesignFile", "read_design_file", "FEASIBILITY_TOL", "FrontPoint", "demand_cfg", "demand_front",
    "REFERENCE_Q", "REFERENCE_RHO", "REFERENCE_OFFSETS_M", "FullStateReference",
    "full_state_reference",
    "BLEND_VARS", "design_compensator", "ProblemSet", "RobustEvaluation", "RobustReport",
    "continue_to_model", "robust_report", "robust_sets", "sample_models",
    "REFERENCE_RULES", "mode_names_along", "per_set_config",
    "ACTUATOR_LIMITS", "CONVERGED_REASONS", "NO_CONTROL_DESIGN", "OPTIMISE_METHODS",
    "design_kkt_residual", "optimise_minimax", "STOP_REASONS", "StartResult", "StopRule",
    "best_start", "convergence", "optimise_starts", "projected_gradient_norm",
    "start_designs",
    "BOUNDS", "COMPENSATOR_VARS", "DEFAULT_GRID", "DESIGN_VARS", "GEOMETRY_VARS",
    "OPT_SPEED_INDEX", "OUTPUT_NAMES", "PAPER_DESIGN", "QUICK_GRID", "ROLLS_DEG", "STUDIES",
    "VERIFY_SPEEDS_M_S", "DesignEvaluation", "DesignVariables", "ForcingSpec", "GridSpec",
    "LossConfig", "StudyGrid", "apply_design", "bounds_arrays", "check_design",
    "constraint_values", "continuation_of", "continue_spec", "da0_line", "design_dict",
    "design_loci", "design_loss", "design_vector", "evaluate_design", "grid_loss_and_gradient",
    "grid_outputs", "grid_outputs_and_jacobian", "kc_omega_landscape",
    "loci_metrics", "make_config", "optimise", "project_to_box", "plant_directions",
    "point_outputs", "COMPENSATOR_MODES",
    "random_designs", "setup_problem", "forced_metrics", "forced_window_peaks", "soft_min",
    "spec_at_points", "spec_from_grid", "weighted_mean",
]
