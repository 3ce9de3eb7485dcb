"""Solvers: MILP/LP backends (:mod:`mtlmilp.solvers.backends`) and the synthesis
algorithms built on them (added as further modules of this package)."""
