"""All figures of the project: one module per area (axial, analyzers, coupled, cosim).

Every module uses the Agg backend and writes PNG files; import the functions from here.
"""

import matplotlib

matplotlib.use("Agg")

from .analyzers import plot_analysis, plot_fig4, plot_fig7, plot_fig8, plot_fig9  # noqa: E402, F401
from .axial import draw_zones, phase_portrait, plot_axial  # noqa: E402
from .cosim import plot_cosim  # noqa: E402, F401
from .coupled import plot_coupled  # noqa: E402, F401
from .harmonic_balance import plot_hb_error  # noqa: E402, F401

__all__ = ["draw_zones", "phase_portrait", "plot_axial"]
