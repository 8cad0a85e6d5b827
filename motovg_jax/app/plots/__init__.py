"""Plots: one function per figure kind. Each takes the data dict a study computed and
returns a matplotlib Figure (the Agg backend is used; nothing is shown)."""

from ._design import plot_design_convergence as plot_design_convergence
from ._design import plot_design_forced as plot_design_forced
from ._design import plot_design_loci as plot_design_loci
from ._design import plot_landscape as plot_landscape
from ._design import plot_pareto as plot_pareto
from ._design import plot_robust_report as plot_robust_report
from ._design import plot_schedule as plot_schedule
from ._figures import plot_actuator_force as plot_actuator_force
from ._figures import plot_bode as plot_bode
from ._figures import plot_spring_vs_da as plot_spring_vs_da
from ._figures import plot_spring_vs_theta as plot_spring_vs_theta
from ._loci import plot_forced as plot_forced
from ._loci import plot_nyquist as plot_nyquist
from ._loci import plot_root_loci as plot_root_loci
from ._sensitivity import plot_tornado as plot_tornado
from ._uncertainty import plot_uncertainty_bands as plot_uncertainty_bands  # noqa: E402
from ._uncertainty import plot_uncertainty_histograms as plot_uncertainty_histograms  # noqa: E402
