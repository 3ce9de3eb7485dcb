"""Matplotlib figures: ``ax=`` in, what was drawn out, never ``plt.show()``.

:mod:`.trajectory` draws a problem and one result (a team: every agent in its colour, the shared
regions once); animations of a plan and receding-horizon figures live in their own module
(``plotting/animation.py``).
"""

from .trajectory import (
    PathGroup, ScenarioPlot, axis_specs, closest_approach, output_path, path_groups, plot_inputs, plot_layout,
    plot_regions, plot_scenario, plot_trajectory, world_polarity, world_regions,
)

__all__ = ["PathGroup", "ScenarioPlot", "axis_specs", "closest_approach", "output_path", "path_groups", "plot_inputs",
           "plot_layout", "plot_regions", "plot_scenario", "plot_trajectory", "world_polarity", "world_regions"]
