"""Matplotlib figures: ``ax=`` in, what was drawn out, never ``plt.show()``.

:mod:`.trajectory` draws a problem and one result; receding-horizon animations
live in their own module (``plotting/animation.py``).
"""

from .trajectory import (
    ScenarioPlot, axis_specs, output_path, plot_inputs, plot_layout, plot_regions, plot_scenario, plot_trajectory,
)

__all__ = ["ScenarioPlot", "axis_specs", "output_path", "plot_inputs", "plot_layout", "plot_regions",
           "plot_scenario", "plot_trajectory"]
