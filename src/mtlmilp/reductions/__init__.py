"""Reductions: the reformulations between the user's :class:`~mtlmilp.problem.Problem` and a method."""
