"""Text labels that do not run into one another: region names, critical points, "appears at t".

Matplotlib writes every annotation where it is told, so two regions side by side, or a region
label next to a critical point, print on top of each other.  :func:`place_labels` moves each
label, in order, to the nearest offset around where it was put at which its box overlaps no
label placed before it and none of the ``fixed`` artists (e.g. step numbers on a path).
"""

from __future__ import annotations

import itertools
from typing import Sequence, cast

__all__ = ["place_labels", "overlapping_pairs"]

#: Offsets tried, in multiples of the label's own height / width, nearest first.
_RINGS = 4
#: Points of clearance around each label: two labels that only touch still read as one.
PAD_POINTS = 1.5


def _candidates(width: float, height: float):
    """Offsets (points) to try, nearest first: below and above before beside."""
    out = [(0.0, 0.0)]
    for r in range(1, _RINGS + 1):
        ring = []
        for i, j in itertools.product(range(-r, r + 1), repeat=2):
            if max(abs(i), abs(j)) == r:
                ring.append((i * 0.6 * width, j * 1.1 * height))
        ring.sort(key=lambda d: (abs(d[0]) > 0, abs(d[0]) + abs(d[1])))
        out += ring
    return out


def _renderer(fig):
    canvas = fig.canvas
    get = getattr(canvas, "get_renderer", None)
    if get is None:  # a backend without one: draw once on Agg
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        canvas = FigureCanvasAgg(fig)
        get = canvas.get_renderer
    return get()


def _area(a, b) -> float:
    w = min(a.x1, b.x1) - max(a.x0, b.x0)
    h = min(a.y1, b.y1) - max(a.y0, b.y0)
    return w * h if w > 0 and h > 0 else 0.0


def _offset_points(ann) -> tuple[float, float] | None:
    """``ann``'s text offset from its anchor in points (a label written at its anchor is switched to
    offset coordinates), or ``None`` for a label placed some other way (left where it is)."""
    if ann.anncoords == "offset points":
        return cast("tuple[float, float]", tuple(map(float, ann.xyann)))  # xyann is a pair
    if ann.anncoords == ann.xycoords and tuple(ann.xyann) == tuple(ann.xy):
        ann.set_anncoords("offset points")
        ann.xyann = (0.0, 0.0)
        return 0.0, 0.0
    return None


def place_labels(ax, movable: Sequence, fixed: Sequence = ()) -> None:
    """Move each annotation of ``movable`` (in order: earlier ones keep their place first) clear of the others.

    A label is tried at offsets around its own position (nearest first, within four label sizes);
    it takes the first where its box meets no label already placed and no artist of ``fixed`` and
    stays inside the panel, else the one with the least overlap (area outside the panel counted as overlap).  Only annotations move; ``fixed`` may hold any artist
    with a window extent.
    """
    movable = [a for a in movable if a is not None and a.get_visible()]
    if not movable:
        return
    fig = ax.figure
    renderer = _renderer(fig)
    ax.apply_aspect()
    pad = PAD_POINTS * fig.dpi / 72.0
    frame = ax.get_window_extent(renderer)  # a label is kept inside its panel where it can be
    placed = [a.get_window_extent(renderer).padded(pad) for a in fixed if a.get_visible()]
    for ann in movable:
        base = _offset_points(ann)
        if base is None:
            placed.append(ann.get_window_extent(renderer).padded(pad))
            continue
        box = ann.get_window_extent(renderer)
        scale = 72.0 / fig.dpi
        best, best_cost = base, None
        for dx, dy in _candidates(box.width * scale, box.height * scale):
            ann.xyann = (base[0] + dx, base[1] + dy)
            ext = ann.get_window_extent(renderer).padded(pad)
            cost = sum(_area(ext, p) for p in placed) + (ext.width * ext.height - _area(ext, frame))  # + outside
            if best_cost is None or cost < best_cost - 1e-9:
                best, best_cost = ann.xyann, cost
            if cost == 0.0:
                break
        ann.xyann = best
        placed.append(ann.get_window_extent(renderer).padded(pad))


def overlapping_pairs(texts: Sequence, renderer=None) -> list[tuple[str, str]]:
    """The pairs of ``texts`` (visible Text artists) whose boxes overlap, by their text (for tests and checks)."""
    texts = [t for t in texts if t.get_visible() and t.get_text()]
    if not texts:
        return []
    renderer = renderer or _renderer(texts[0].figure)
    boxes = [t.get_window_extent(renderer) for t in texts]
    return [(texts[i].get_text(), texts[j].get_text()) for i, j in itertools.combinations(range(len(texts)), 2)
            if _area(boxes[i], boxes[j]) > 0.0]
