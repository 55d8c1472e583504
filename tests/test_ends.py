"""Oblique path ends printed past the edge (``icfprint.slicer.ends``): the triangle areas against exact
polygon geometry, the refusals, and the slice with and without the overshoot."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString

from icfprint import director as D
from icfprint.slicer import SliceSettings, slice_field, slice_quality
from icfprint.slicer.ends import MAX_COT, overshoot_oblique_ends

W = 0.2
SQUARE = shapely.box(0.0, 0.0, 10.0, 10.0)


def _line_onto_bottom(theta_deg: float, x_end: float = 5.0, length: float = 3.0) -> np.ndarray:
    """A straight line ending on the square's bottom edge y = 0 at (x_end, 0), meeting it at theta."""
    t = np.array([math.cos(math.radians(theta_deg)), -math.sin(math.radians(theta_deg))])
    end = np.array([x_end, 0.0])
    return np.stack([end - length * t, end - 0.5 * length * t, end])


def _triangles(line: np.ndarray, shape) -> tuple[float, float]:
    """(unprinted area beside the end, area printed outside) of the flat-ended band of width W on
    ``line``, exactly (shapely): the hole is what the band, continued far past its end, would print
    inside the shape and the band does not."""
    band = LineString(line).buffer(0.5 * W, cap_style="flat")
    t = (line[-1] - line[-2]) / np.linalg.norm(line[-1] - line[-2])
    far = LineString(np.vstack([line, line[-1] + 5.0 * t])).buffer(0.5 * W, cap_style="flat")
    return far.intersection(shape).difference(band).area, band.difference(shape).area


@pytest.mark.parametrize("theta_deg", [30.0, 45.0, 60.0, 80.0])
@pytest.mark.parametrize("ratio", [0.0, 0.5, 1.0])
def test_overshoot_shrinks_the_hole_to_the_closed_form(theta_deg, ratio):
    """An end meeting an edge at theta leaves a hole and prints outside, each w^2 cot(theta) / 8 (two
    right triangles, legs w/2 and (w/2) cot theta). Moved past the edge by f (w/2) cot theta, the hole is
    (1 - f)^2 of that and the outside (1 + f)^2, here measured on exact polygons (to 1e-9 mm^2)."""
    line = _line_onto_bottom(theta_deg)
    (moved,) = overshoot_oblique_ends([line], [np.full(3, W)], SQUARE, ratio=ratio)
    cot = 1.0 / math.tan(math.radians(theta_deg))
    triangle = W * W * cot / 8.0
    hole, outside = _triangles(moved, SQUARE)
    assert hole == pytest.approx(triangle * (1.0 - ratio) ** 2, abs=1e-9)
    assert outside == pytest.approx(triangle * (1.0 + ratio) ** 2, abs=1e-9)
    # only the end moved, along the line, and the centre line ends f (w/2) cos(theta) below the edge
    np.testing.assert_array_equal(moved[:-1], line[:-1])
    assert -moved[-1, 1] == pytest.approx(ratio * 0.5 * W * math.cos(math.radians(theta_deg)), abs=1e-12)


def test_a_shallow_end_overshoots_by_the_capped_length():
    """At 10 deg, cot = 5.7 is capped at MAX_COT: the end moves f (w/2) MAX_COT along the line."""
    line = _line_onto_bottom(10.0)
    (moved,) = overshoot_oblique_ends([line], [np.full(3, W)], SQUARE, ratio=0.5)
    assert np.linalg.norm(moved[-1] - line[-1]) == pytest.approx(0.5 * 0.5 * W * MAX_COT, rel=1e-12)


def test_ends_off_the_edge_rings_and_ratio_zero_are_left_alone():
    inner = np.array([[2.0, 2.0], [3.0, 3.0], [4.0, 3.5]])  # ends inside
    ring = np.array([[4.0, 4.0], [6.0, 4.0], [6.0, 6.0], [4.0, 4.0]])
    lines = [inner, ring, _line_onto_bottom(45.0)]
    widths = [np.full(len(l), W) for l in lines]
    out = overshoot_oblique_ends(lines, widths, SQUARE, ratio=0.5)
    assert out[0] is inner and out[1] is ring
    assert out[2][-1, 1] < 0.0
    assert overshoot_oblique_ends(lines, widths, SQUARE, ratio=0.0) is lines


def test_an_overshoot_that_would_run_back_into_the_shape_is_not_printed():
    """A slot 0.02 mm wide below the end: past the slot's near edge the overshoot (0.1 mm long at 45 deg)
    would cross the slot and print on its far side."""
    shape = SQUARE.difference(shapely.box(0.0, 4.99, 10.0, 5.01))
    t = np.array([1.0, -1.0]) / math.sqrt(2.0)
    end = np.array([5.0, 5.01])
    line = np.stack([end - 2.0 * t, end - t, end])
    (out,) = overshoot_oblique_ends([line], [np.full(3, W)], shape, ratio=1.0)
    np.testing.assert_array_equal(out, line)


def test_overshoots_that_cross_another_path_or_each_other_are_not_printed():
    """Two lines ending on the bottom edge towards each other 0.05 mm apart: their overshoots (0.1 mm at
    45 deg) cross, their bands printing over each other, so neither moves. A line ending 0.05 mm from a
    path that runs out past the edge: its overshoot would cross that path's band, so it stays; the path's
    own ends are on no edge."""
    a = _line_onto_bottom(45.0, x_end=5.0)
    b = a.copy()
    b[:, 0] = 10.05 - b[:, 0]  # mirrored about x = 5.025: heading the other way along the edge
    out = overshoot_oblique_ends([a, b], [np.full(3, W)] * 2, SQUARE, ratio=1.0)
    np.testing.assert_array_equal(out[0], a)
    np.testing.assert_array_equal(out[1], b)
    c = _line_onto_bottom(45.0, x_end=2.0)
    across = np.array([[2.05, 1.0], [2.05, -1.0]])  # leaves the square: its ends are 1 mm off the edge
    out = overshoot_oblique_ends([c, across], [np.full(3, W), np.full(2, W)], SQUARE, ratio=1.0)
    np.testing.assert_array_equal(out[0], c)


def test_an_overshoot_towards_another_band_is_not_printed_but_one_beside_it_is():
    """An end at 45 deg onto the bottom edge at x = 5 heads towards a line ending square on at x = 5.15:
    its overshoot (0.1 mm) would come 0.08 mm from that line's centre, so its band would print over that
    line's more than half of what it fills inside the shape, and it stays. Two parallel lines one width apart, both
    ending at 45 deg: their overshoots are a width apart too, so both move. 0.15 mm apart (their bands
    overlapping already), what moves adds no overlap between their bands (exact polygons)."""
    a = _line_onto_bottom(45.0, x_end=5.0)
    square_on = np.array([[5.15, 2.0], [5.15, 1.0], [5.15, 0.0]])
    out = overshoot_oblique_ends([a, square_on], [np.full(3, W)] * 2, SQUARE, ratio=1.0)
    np.testing.assert_array_equal(out[0], a)
    beside = _line_onto_bottom(45.0, x_end=5.0 + W * math.sqrt(2.0))
    out = overshoot_oblique_ends([a, beside], [np.full(3, W)] * 2, SQUARE, ratio=1.0)
    assert out[0][-1, 1] < 0.0 and out[1][-1, 1] < 0.0
    assert shapely.distance(LineString(out[0]), LineString(out[1])) == pytest.approx(W, abs=1e-9)
    close = _line_onto_bottom(45.0, x_end=5.0 + 0.15 * math.sqrt(2.0))
    out = overshoot_oblique_ends([a, close], [np.full(3, W)] * 2, SQUARE, ratio=1.0)

    def overlap(first, second):
        band = [LineString(line).buffer(0.5 * W, cap_style="flat") for line in (first, second)]
        return band[0].intersection(band[1]).area

    assert overlap(*out) <= overlap(a, close) + 1e-12


def test_an_overshoot_beside_a_band_that_covers_its_triangle_is_not_printed():
    """A line at 15 deg onto the bottom edge with a neighbour 0.1 mm beside it (their bands overlapping by
    half) that runs on past its end: the triangle beside the end is the neighbour's already, so the
    overshoot would print only over the neighbour's band (the review's case)."""
    theta = math.radians(15.0)
    t = np.array([math.cos(theta), -math.sin(theta)])
    n = np.array([math.sin(theta), math.cos(theta)])
    end = np.array([5.0, 0.0])
    a = np.stack([end - 3.0 * t, end - 1.5 * t, end])
    b = a + 0.1 * n + 0.25 * t
    assert SQUARE.contains(shapely.Point(b[-1]))
    out = overshoot_oblique_ends([a, b], [np.full(3, W)] * 2, SQUARE, ratio=0.5)
    np.testing.assert_array_equal(out[0], a)


def test_an_end_in_a_corner_is_left_on_it():
    """An end exactly on the square's corner meets two edges: which one its triangle lies against is a
    rounding question (0.025 against 0.1 mm at 30 / 60 deg), so it stays. ``corners`` finds the square's
    four and none of a disk's many small turns."""
    from icfprint.slicer.ends import corners

    t = np.array([math.cos(math.radians(30.0)), -math.sin(math.radians(30.0))])
    line = np.stack([np.array([10.0, 0.0]) - 2.0 * t, np.array([10.0, 0.0]) - t, np.array([10.0, 0.0])])
    (out,) = overshoot_oblique_ends([line], [np.full(3, W)], SQUARE, ratio=0.5)
    np.testing.assert_array_equal(out, line)
    assert len(corners(SQUARE)) == 4 and len(corners(D.disk(radius_mm=5.0))) == 0


@pytest.mark.parametrize("variable_width", [False, True])
def test_the_slice_differs_from_the_unmoved_one_only_at_ends_past_the_edge(variable_width):
    """A uniform 30 deg field in an L-shape, sliced with and without the overshoot: the same paths, the
    same vertices but for ends, each moved outwards along its last segment by at most f (w/2) MAX_COT, so
    left at most f w / 2 past the edge it meets (w its printed width). Coverage rises by most of the holes the flat ends
    left: measured 98.53 -> 99.55 % at constant width, 98.82 -> 99.38 % at variable width; spill is
    1.44 -> 3.08 % and 0.95 -> 1.93 %."""
    shape = D.polygon(points_mm=[(0, 0), (8, 0), (8, 3), (3, 3), (3, 7), (0, 7)])
    field = D.uniform(shape=shape, angle_rad=math.radians(30.0))
    base = SliceSettings(variable_width=variable_width, end_overshoot=0.0)
    moved_settings = SliceSettings(variable_width=variable_width)
    before, after = slice_field(field, base), slice_field(field, moved_settings)
    f = moved_settings.end_overshoot
    bound = f * 0.5 * after.width_mm.max() * MAX_COT
    assert before.n_paths == after.n_paths
    # the travel order may change with the ends: each path is matched to the unmoved one (either way round)
    # whose vertices it shares but for its ends
    unmatched = set(range(before.n_paths))
    moved_ends = 0
    for p in range(after.n_paths):
        points = after.path(p)
        width = after.width_mm[after.starts[p]:after.starts[p + 1]]
        match = None
        for q in unmatched:
            other = before.path(q)
            if len(other) != len(points):
                continue
            for flip in (False, True):
                candidate = other[::-1] if flip else other
                if np.array_equal(candidate[1:-1], points[1:-1]) and np.abs(candidate - points).max() <= bound + 1e-12:
                    other_width = before.width_mm[before.starts[q]:before.starts[q + 1]]
                    match = q, candidate, other_width[::-1] if flip else other_width
                    break
            if match:
                break
        assert match is not None, f"path {p} is not an unmoved path with its ends moved"
        q, candidate, other_width = match
        unmatched.discard(q)
        np.testing.assert_array_equal(width, other_width)
        for end, inner in ((0, 1), (-1, -2)):
            step = points[end] - candidate[end]
            if np.any(step):
                moved_ends += 1
                along = candidate[end] - candidate[inner]
                # along the last segment, outwards
                assert abs(step[0] * along[1] - step[1] * along[0]) < 1e-9 * np.linalg.norm(along)
                assert step @ along > 0.0
    assert moved_ends >= 20  # the L's oblique edges end dozens of lines
    is_end = np.zeros(len(after.points), dtype=bool)
    is_end[after.starts[:-1]] = is_end[after.starts[1:] - 1] = True
    outside = shapely.distance(field.shape, shapely.points(after.points))
    assert outside[~is_end].max() < 1e-6
    # f w / 2 past the edge each end meets; from the shape, farther only beside a convex corner (the
    # L's outer corners), where the point nearest it is the corner: never farther than the move itself
    assert outside.max() <= bound + 1e-9
    assert np.median(outside[outside > 1e-6]) <= f * 0.5 * after.width_mm.max()
    q0, q1 = slice_quality(before, field), slice_quality(after, field)
    assert q1["coverage"] > q0["coverage"] + 0.004
    assert q1["overlap"] <= q0["overlap"] + 0.002


def test_end_overshoot_is_validated():
    for bad in (-0.1, 1.5, float("nan"), True, "0.5"):
        with pytest.raises(ValueError, match="end_overshoot"):
            SliceSettings(end_overshoot=bad)


# --- variable width: the band of an oblique end keeps its width up to the edge (spacing.oblique_end_zones)

WIDE = (20.0, 10.0)


def _parallel_lines_onto_bottom(theta_deg: float, size=WIDE, spacing: float = W, count: int = 9) -> list[np.ndarray]:
    """Parallel straight lines ``spacing`` apart about the middle of a rectangle of ``size`` (mm, 10 mm
    high), each from its top edge down to its bottom edge, which they meet at theta; densified as
    variable width densifies them."""
    from icfprint.slicer.fill import densify

    t = np.array([math.cos(math.radians(theta_deg)), -math.sin(math.radians(theta_deg))])
    normal = np.array([-t[1], t[0]])
    lines = []
    for k in range(count):
        # a point on the line, then its crossings of y = 10 and y = 0
        p = 0.5 * np.asarray(size) + (k - count // 2) * spacing * normal
        top, bottom = p + ((10.0 - p[1]) / t[1]) * t, p + (-p[1] / t[1]) * t
        lines.append(densify(np.stack([top, bottom]), 0.25 * spacing))
    return lines


@pytest.mark.parametrize("theta_deg", [30.0, 45.0, 60.0])
def test_an_oblique_end_zone_runs_to_where_the_neighbour_beside_it_ends(theta_deg):
    """Independent reference, plane geometry: of parallel lines d apart that end on a straight edge at
    theta, the neighbour on the edge's side ends d cot(theta) before a line does (along it); nearer its
    end than that, the line's free space on that side is cut by the edge. The zone's last vertex must
    lie within one vertex step (d / 4) short of that, give or take the probe's resolution (cap / 256)."""
    from icfprint.slicer.fill import arc_lengths
    from icfprint.slicer.grid import sample_field
    from icfprint.slicer.spacing import half_extents, oblique_end_zones

    field = D.uniform(shape=D.rect(size_mm=WIDE), angle_rad=-math.radians(theta_deg))
    grid = sample_field(field, cell_mm=0.01, margin_mm=0.4)
    lines = _parallel_lines_onto_bottom(theta_deg)
    cap, tol = 0.24, 0.05 * W
    zones = oblique_end_zones(lines, half_extents(lines, grid, spacing=W, cap=cap, outside_tolerance=tol),
                              grid, cap=cap, outside_tolerance=tol)
    expected = W / math.tan(math.radians(theta_deg))
    for line, zone in zip(lines[1:-1], zones[1:-1]):  # the outer lines have no neighbour on one side
        arc = arc_lengths(line)
        bottom_zone = zone & (arc > 0.5 * arc[-1])
        assert bottom_zone.any()
        reach = arc[-1] - arc[bottom_zone].min()
        assert expected - 0.25 * W - cap / 256.0 <= reach <= expected + cap / 256.0, (reach, expected)


def test_a_shallow_end_has_no_zone():
    """At 15 deg (cot 3.7 > MAX_COT) a line runs beside the edge: its band narrows to fit, no zone."""
    from icfprint.slicer.grid import sample_field
    from icfprint.slicer.spacing import half_extents, oblique_end_zones

    size = (40.0, 10.0)  # the lines run 37 mm across
    field = D.uniform(shape=D.rect(size_mm=size), angle_rad=-math.radians(15.0))
    grid = sample_field(field, cell_mm=0.01, margin_mm=0.4)
    lines = _parallel_lines_onto_bottom(15.0, size)
    cap, tol = 0.24, 0.05 * W
    zones = oblique_end_zones(lines, half_extents(lines, grid, spacing=W, cap=cap, outside_tolerance=tol),
                              grid, cap=cap, outside_tolerance=tol)
    assert not any(zone.any() for zone in zones[1:-1])


L_SHAPE = [(0, 0), (8, 0), (8, 3), (3, 3), (3, 7), (0, 7)]


@pytest.mark.parametrize("deg", [30.0, 45.0, 60.0])
@pytest.mark.parametrize("outline", ["rectangle", "L-shape"])
def test_variable_width_prints_a_uniform_field_straight_up_to_oblique_edges(outline, deg):
    """A uniform field's exact lines are straight; at variable width they keep their spacing's width up
    to an edge they meet at 30-60 deg, where their ends are printed past it as at constant width. Checked
    by the raster (independent of the slicer): the variable-width targets (coverage >= 99.5 %, overlap
    <= 2 %) and a mean director error under 0.1 deg (the widths that fill the shape's remainder move
    the lines a little). With the edge allowed to narrow the end bands and recentring to bend them, these
    six slices covered 99.25-99.54 % at 0.19-0.41 deg."""
    shape = D.rect(size_mm=(8.0, 5.0)) if outline == "rectangle" else D.polygon(points_mm=L_SHAPE)
    field = D.uniform(shape=shape, angle_rad=math.radians(deg))
    q = slice_quality(slice_field(field, SliceSettings(variable_width=True)), field)
    assert q["coverage"] >= 0.995
    assert q["overlap"] <= 0.02
    assert q["angle_error_deg"] < 0.1
