"""Regions that change over time: which polytope a region is at each sample step.

A world that changes (a region appears, moves or disappears at time ``t``)
changes the formula's atoms **from ``t`` on**; the past is judged against the
world as it was (docs/conventions.md, "Regions that change over time").
:class:`RegionSchedule` holds that piecewise-constant history.  As a mapping
it gives the regions of the *last* segment (the current world), so code that
only needs "the regions" keeps working; :meth:`RegionSchedule.at` gives the
polytope of a region at a step.

A history entry ``(s, P)`` says "``P`` holds on the steps before ``s``"
(back to the previous entry's ``s``, or 0)::

    history = {"A": ((4, P_old),)}      # A is P_old on steps 0..3, regions["A"] from step 4 on
"""

from __future__ import annotations

import bisect
from typing import Iterator, Mapping, Sequence

from ..errors import RegionError
from .polytope import Polytope

__all__ = ["RegionSchedule"]


class RegionSchedule(Mapping):
    """Per-step regions: ``current`` from the last change on, ``history`` before it.

    Parameters
    ----------
    current : mapping of str to Polytope
        The regions from the last change on (what a mapping lookup returns).
    history : mapping of str to sequence of (int, Polytope), optional
        ``history[name] = ((s_1, P_1), (s_2, P_2), ...)`` with ``0 < s_1 < s_2 < ...``:
        region ``name`` is ``P_1`` on steps ``0 .. s_1 - 1``, ``P_2`` on ``s_1 .. s_2 - 1``,
        and ``current[name]`` from ``s_last`` on.

    Examples
    --------
    >>> from mtlmilp.geometry import Polytope, RegionSchedule
    >>> old, new = Polytope.box([0], [1]), Polytope.box([5], [6])
    >>> s = RegionSchedule({"A": new}, {"A": ((3, old),)})
    >>> s.at("A", 2) is old, s.at("A", 3) is new, s["A"] is new
    (True, True, True)
    """

    def __init__(self, current: Mapping[str, Polytope],
                 history: Mapping[str, Sequence[tuple[int, Polytope]]] | None = None):
        self._current = dict(current)
        hist: dict[str, tuple[tuple[int, Polytope], ...]] = {}
        for name, entries in dict(history or {}).items():
            if name not in self._current:
                raise RegionError(f"region '{name}' has a history but no current polytope")
            entries = tuple((int(s), p) for s, p in entries)
            steps = [s for s, _ in entries]
            if any(s <= 0 for s in steps) or any(b <= a for a, b in zip(steps, steps[1:])):
                raise RegionError(f"region '{name}': history steps must be positive and increasing, got {steps}")
            for _, p in entries:
                if not isinstance(p, Polytope):
                    raise RegionError(f"region '{name}': history entries must be Polytopes, got {type(p).__name__}")
            if entries:
                hist[name] = entries
        self._history = hist
        self._ends = {name: [s for s, _ in e] for name, e in hist.items()}

    # --- mapping: the current world ---------------------------------------------
    def __getitem__(self, name: str) -> Polytope:
        return self._current[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._current)

    def __len__(self) -> int:
        return len(self._current)

    def __repr__(self) -> str:
        return f"RegionSchedule({sorted(self._current)}, changing={sorted(self._history)})"

    # --- time ---------------------------------------------------------------------
    @property
    def history(self) -> Mapping[str, tuple[tuple[int, Polytope], ...]]:
        return dict(self._history)

    @property
    def changing(self) -> frozenset[str]:
        """Regions that are not the same polytope at every step."""
        return frozenset(self._history)

    def version(self, name: str, k: int) -> int:
        """Index of the segment that step ``k`` falls in (0 for a region that never changes).

        Two steps with the same version see the same polytope, so encoders cache per version.
        """
        ends = self._ends.get(name)
        return 0 if ends is None else bisect.bisect_right(ends, k)

    def at(self, name: str, k: int) -> Polytope:
        """The polytope of region ``name`` at step ``k``."""
        ends = self._ends.get(name)
        if ends is None:
            return self._current[name]
        j = bisect.bisect_right(ends, k)
        return self._current[name] if j == len(ends) else self._history[name][j][1]

    def segments(self, name: str, n_samples: int) -> list[tuple[int, int, Polytope]]:
        """``[(start, stop, polytope)]`` covering steps ``0 .. n_samples - 1`` (empty segments left out)."""
        out, start = [], 0
        for s, p in self._history.get(name, ()):
            if s > start and start < n_samples:
                out.append((start, min(s, n_samples), p))
            start = max(start, s)
        if start < n_samples:
            out.append((start, n_samples, self._current[name]))
        return out

    def regions_at(self, k: int) -> dict[str, Polytope]:
        """Every region as it is at step ``k``."""
        return {name: self.at(name, k) for name in self._current}

    @classmethod
    def from_changes(cls, initial: Mapping[str, Polytope],
                     changes: Sequence[tuple[int, str, Polytope]]) -> "RegionSchedule":
        """From the regions at step 0 and changes ``(step, name, polytope)``: ``name`` is ``polytope`` from ``step`` on.

        Changes are applied in order of step (a later entry for the same step wins; callers
        that must refuse duplicates check before).
        """
        current = dict(initial)
        history: dict[str, list[tuple[int, Polytope]]] = {}
        for step, name, poly in sorted(changes, key=lambda c: c[0]):
            if name not in current:
                raise RegionError(f"a change at step {step} names region '{name}', which has no polytope at step 0")
            if step <= 0:
                current[name] = poly
                continue
            entries = history.setdefault(name, [])
            if entries and entries[-1][0] == step:
                current[name] = poly  # same step: the polytope before it is unchanged
                continue
            entries.append((step, current[name]))
            current[name] = poly
        return cls(current, history)
