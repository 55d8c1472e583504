"""Path ends that meet the shape's edge at an angle: how far past the edge their flat end is printed.

A band of width w whose centre line ends on an edge it meets at an angle theta (0 along the edge, 90
square on) ends in a flat cap across the line. The cap crosses the edge at its middle, so it leaves a
triangle unprinted on one side and prints one outside on the other, each (w/2) deep across the line and
(w/2) cot(theta) long along it: w^2 cot(theta) / 8 of area. Continuing the line past the edge by a
fraction f of that length, f (w/2) cot(theta), shrinks the hole to (1 - f)^2 of it and grows the outside
triangle to (1 + f)^2: f = 0.5 prints three quarters of the hole for 1.25 more triangles outside, with the
centre line at most f (w/2) cos(theta) past the edge.

Measured at variable width (coverage / spill %; ``python benchmarks/bench_slicer.py --overshoot``):
f = 0, 0.5, 1 on a uniform 30 deg field in an 8 x 7 mm L-shape 98.82 / 0.95, 99.38 / 1.93, 99.58 / 3.27;
the S- 6.5 x 16 mm fold (its short sides) 99.54 / 0.18, 99.60 / 0.36, 99.61 / 0.58; a radial 10 mm square
about an off-centre point 99.32 / 0.32, 99.60 / 0.74, 99.71 / 1.34. Overlap moves by under 0.1 %: an
overshoot that would print over another band is not made (without that rule the arc strip's ends,
converging on its top edge, overlapped each other past it: +0.2 %).
"""
from __future__ import annotations

import numpy as np
import shapely

# An end counts as on the edge within this distance (mm) of the exact boundary: ends are bisected onto
# the grid's signed distance, exact within 3 grid cells of the edge to well under this
ON_EDGE_MM = 1e-3
# cot(theta) is capped here (theta >= 26.6 deg): a line that meets an edge more shallowly runs beside it,
# and its triangle is a long sliver that a longer overshoot would print mostly outside
MAX_COT = 2.0
# An overshoot that runs back into the shape (a slot or a hole narrower than it) is not printed: its
# segment may lie inside the shape by no more than this (mm), the end's own distance from the edge
INSIDE_SLACK_MM = 2e-3
# Bands of neighbouring lines abut at their half widths' sum; an overshoot may come this fraction of it
# near another path (parallel lines at the spacing are just that far apart, to rounding; variable-width
# seams are fitted by least squares, to micrometres)
BAND_CLEARANCE = 0.98


def farthest_overshoot_mm(ratio: float, width_mm: float, max_cot: float = MAX_COT) -> float:
    """The most an end of a path of (at most) ``width_mm`` is moved: ``ratio`` x (w/2) x ``max_cot``."""
    return ratio * 0.5 * width_mm * max_cot


def edge_tangents(shape, points: np.ndarray) -> np.ndarray:
    """Unit tangent of the shape's boundary at its point nearest each of ``points`` (n, 2): the direction
    of the nearest boundary segment (exact, shapely)."""
    segments = []
    for polygon in getattr(shape, "geoms", [shape]):
        for ring in [polygon.exterior, *polygon.interiors]:
            xy = np.asarray(ring.coords)
            segments.append(np.stack([xy[:-1], xy[1:]], axis=1))
    segments = np.concatenate(segments)
    segments = segments[np.hypot(*(segments[:, 1] - segments[:, 0]).T) > 0.0]
    tree = shapely.STRtree(shapely.linestrings(segments))
    nearest = tree.nearest(shapely.points(points))
    direction = segments[nearest, 1] - segments[nearest, 0]
    return direction / np.hypot(direction[:, 0], direction[:, 1])[:, None]


def _too_near(overshoots, starts, others, clearance) -> np.ndarray:
    """Whether each overshoot comes nearer its ``other`` geometry than ``clearance`` (the two bands' half
    widths) and, by more than that clearance's share BAND_CLEARANCE leaves, nearer than its start (the
    end before the move) already is: lines that end side by side at their spacing (rounded a little
    under it) keep their overshoots. Exact distances, shapely."""
    along = shapely.distance(overshoots, others)
    at_start = shapely.distance(starts, others)
    slack = (1.0 - BAND_CLEARANCE) * clearance
    return along < np.minimum(clearance - slack, at_start - slack)


def _width_at(line: np.ndarray, width: np.ndarray, along: float) -> float:
    """The width of ``line`` (per vertex) at arc length ``along``, linear between vertices."""
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(line, axis=0).T))])
    return float(np.interp(along, arc, width))


def _near_another_band(lines, widths, owner, overshoot, starts, stops, half) -> np.ndarray:
    """Whether each overshoot (of path ``owner``, half width ``half``, from ``starts`` to ``stops``) comes
    too near another path (``_too_near``; the other's half width where it passes nearest the overshoot's
    far end)."""
    drawn = np.array([k for k, line in enumerate(lines) if len(line) >= 2])
    paths = np.array([shapely.LineString(lines[k]) for k in drawn], dtype=object)
    reach = float(half.max()) + 0.5 * max(float(np.max(widths[k])) for k in drawn)
    mine, other = shapely.STRtree(paths).query(overshoot, predicate="dwithin", distance=reach)
    foreign = owner[mine] != drawn[other]
    mine, other = mine[foreign], other[foreign]
    if not len(mine):
        return np.zeros(len(overshoot), dtype=bool)
    position = shapely.line_locate_point(paths[other], stops[mine])
    other_half = np.array([0.5 * _width_at(lines[drawn[o]], widths[drawn[o]], s) for o, s in zip(other, position)])
    too_near = _too_near(overshoot[mine], starts[mine], paths[other], half[mine] + other_half)
    near = np.zeros(len(overshoot), dtype=bool)
    near[mine[too_near]] = True
    return near


def overshoot_oblique_ends(lines: list[np.ndarray], widths: list[np.ndarray], shape, *, ratio: float,
                           max_cot: float = MAX_COT) -> list[np.ndarray]:
    """``lines`` with each end on the shape's edge moved along its last segment past the edge by ``ratio``
    x (w/2) cot(theta) (module docstring; w the end segment's printed width, cot capped at ``max_cot``).

    An end is left where it is if its overshoot would run back into the shape, or come nearer another
    path or another end's overshoot than their bands' half widths and nearer than the end already is
    (``_too_near``). Only end vertices move; widths are unchanged."""
    if ratio <= 0.0 or not lines:
        return lines
    ends, tangents, where, half_widths = [], [], [], []
    for k, (line, width) in enumerate(zip(lines, widths)):
        if len(line) < 2 or np.array_equal(line[0], line[-1]):
            continue  # a ring has no end
        for end, inner in ((0, 1), (-1, -2)):
            t = line[end] - line[inner]
            length = float(np.hypot(t[0], t[1]))
            if length == 0.0:
                continue
            ends.append(line[end])
            tangents.append(t / length)
            where.append((k, end))
            half_widths.append(0.25 * (width[end] + width[inner]))  # half the segment's printed width
    if not ends:
        return lines
    ends, tangents, half_widths = np.asarray(ends), np.asarray(tangents), np.asarray(half_widths)
    on_edge = shapely.distance(shape.boundary, shapely.points(ends)) <= ON_EDGE_MM
    edge = edge_tangents(shape, ends)
    sin = np.abs(tangents[:, 0] * edge[:, 1] - tangents[:, 1] * edge[:, 0])
    cos = np.abs(np.einsum("ij,ij->i", tangents, edge))
    cot = np.minimum(cos / np.maximum(sin, 1e-12), max_cot)
    reach = farthest_overshoot_mm(ratio, 2.0 * half_widths, cot)
    moved = ends + reach[:, None] * tangents
    overshoot = shapely.linestrings(np.stack([ends, moved], axis=1))
    # outward: the end's tangent leaves the shape (the overshoot's far end is outside) and the overshoot
    # does not come back in
    outside = ~shapely.contains_xy(shape, moved[:, 0], moved[:, 1])
    inside_length = shapely.length(shapely.intersection(overshoot, shape))
    candidate = on_edge & outside & (inside_length <= INSIDE_SLACK_MM) & (reach > 0.0)
    index = np.flatnonzero(candidate)
    if not len(index):
        return lines
    # Another path (or overshoot) may not come nearer the overshoot than their two bands' half widths
    # (to BAND_CLEARANCE), unless it is as near the end already: the overshoot is to print the end's own
    # triangle, not over a neighbour's band (lines converging on an edge, ends side by side on it).
    owner = np.array([where[i][0] for i in index])
    starts, overshoot, half = shapely.points(ends[index]), overshoot[index], half_widths[index]
    keep = ~_near_another_band(lines, widths, owner, overshoot, starts, shapely.points(moved[index]), half)
    first, second = shapely.STRtree(overshoot).query(overshoot, predicate="dwithin", distance=2.0 * float(half.max()))
    pair = first != second
    first, second = first[pair], second[pair]
    keep[first[_too_near(overshoot[first], starts[first], overshoot[second], half[first] + half[second])]] = False
    moving = set(owner[keep].tolist())
    out = [line.copy() if k in moving else line for k, line in enumerate(lines)]
    for i in index[keep]:
        k, end = where[i]
        out[k][end] = moved[i]
    return out
