"""The paths of a robust policy under sampled disturbances, drawn under the nominal path.

:func:`plot_disturbed_paths` draws what it is handed (output paths computed by the caller, e.g. the
CLI from :func:`mtlmilp.solvers.adversary.policy_trajectory`); it needs no solver.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

__all__ = ["plot_disturbed_paths"]


def plot_disturbed_paths(ax, paths: Sequence[np.ndarray], *, columns: tuple[int, int] = (0, 1),
                         worst: np.ndarray | None = None, color: str = "tab:blue", label: str | None = None) -> list:
    """Thin translucent lines for ``paths`` (each (N + 1, p) outputs), the ``worst`` path dashed in red.

    Returns the artists drawn (the first sampled line carries ``label``).
    """
    i, j = columns
    out = []
    alpha = float(min(0.5, max(0.04, 8.0 / max(len(paths), 1))))
    for n, y in enumerate(paths):
        y = np.asarray(y, dtype=float)
        (line,) = ax.plot(y[:, i], y[:, j], color=color, lw=0.6, alpha=alpha, zorder=2,
                          label=(label if n == 0 else None))
        out.append(line)
    if worst is not None:
        w = np.asarray(worst, dtype=float)
        (line,) = ax.plot(w[:, i], w[:, j], color="tab:red", lw=1.2, ls="--", zorder=4,
                          label="worst disturbance")
        out.append(line)
    return out
