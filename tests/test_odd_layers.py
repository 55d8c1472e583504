"""Offset (odd) layers at constant width print the edge contours over the slivers the offset leaves
(``layers.sliver_contours``): its rule against closed forms, its no-crossing guarantee, and the
azimuthal disk, whose odd layer covered 95.8 % of it before (layer 0 99.9 %)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely import affinity
from hypothesis import given, settings as hsettings, strategies as st

from icfprint import director as D
from icfprint.slicer import SliceSettings, layer_metrics, slice_field
from icfprint.slicer.fill import is_ring, polyline_length
from icfprint.slicer.grid import sample_field
from icfprint.slicer.layers import SLIVER_BAND_SAMPLES, SLIVER_MIN_HOLE_SHARE, sliver_contours, under_slivers

W = 0.2  # line width = spacing (mm)


def _grid(shape):
    field = D.uniform(shape=shape, angle_rad=0.0)
    return sample_field(field, cell_mm=W / 4, margin_mm=2 * W)


STRIP = D.rect(size_mm=(10.0, 1.0))
STRIP_GRID = _grid(STRIP)
# the bottom edge's contour line, half a width in, as fill.edge_lines lays it
BOTTOM = np.column_stack([np.linspace(0.1, 9.9, 99), np.full(99, 0.1)])


def _line(y, x0=0.0, x1=10.0):
    return np.column_stack([np.linspace(x0, x1, 101), np.full(101, y)])


@pytest.mark.parametrize("offset_ratio", [0.2, 0.23, 0.27, 0.3, 0.5, 1.0])
def test_a_contour_is_printed_where_a_quarter_of_its_band_is_unprinted(offset_ratio):
    """A line d from the contour (parallel) prints all of its band but a stripe d wide: the unprinted
    share is d / w exactly (d <= w). The contour is printed where that is at least 1/4 (the band is
    sampled at 32nds: within 1/64 of it), whole and where it lies."""
    pieces = sliver_contours([_line(0.1 + offset_ratio * W)], [BOTTOM], STRIP_GRID, line_width=W, spacing=W,
                             min_path=1.0)
    expected = offset_ratio >= SLIVER_MIN_HOLE_SHARE + 1 / (2 * SLIVER_BAND_SAMPLES)
    assert offset_ratio <= SLIVER_MIN_HOLE_SHARE - 1 / (2 * SLIVER_BAND_SAMPLES) or expected
    assert len(pieces) == int(expected)
    if expected:
        assert np.array_equal(pieces[0], BOTTOM)


@pytest.mark.parametrize("offset_mm, printed", [(0.08, False), (0.12, True)])
def test_lines_spaced_wider_than_wide_count_only_the_gap_beyond_theirs(offset_mm, printed):
    """At spacing 0.3 mm (0.2 mm lines) the layout leaves 0.1 mm gaps by design: a band sample counts as
    unprinted beyond half the spacing (0.15 mm) from every line. A line d off the contour then leaves
    (d - 0.15 + 0.1) / 0.2 of its band unprinted: 0.15 at d = 0.08 mm (not printed; by half a width
    alone it would be 0.4), 0.35 at 0.12 mm (printed)."""
    pieces = sliver_contours([_line(0.1 + offset_mm)], [BOTTOM], STRIP_GRID, line_width=W, spacing=0.3,
                             min_path=1.0)
    assert len(pieces) == int(printed)


@pytest.mark.parametrize("min_path, printed", [(1.0, False), (0.5, True)])
def test_a_contour_piece_shorter_than_min_path_is_not_printed(min_path, printed):
    """Lines half a width over (half the band unprinted) everywhere, and one on the contour itself from
    x = 0.9 on: the contour is free only from 0.1 to 0.9 less the half width the line covers beyond its
    end (0.8 - 0.1 - a quarter-width point step = 0.65-0.7 mm), under min_path 1 mm, over 0.5 mm."""
    lines = [_line(0.2), _line(0.1, 0.9, 9.9)]
    pieces = sliver_contours(lines, [BOTTOM], STRIP_GRID, line_width=W, spacing=W, min_path=min_path)
    assert len(pieces) == int(printed)
    if printed:
        length = polyline_length(pieces[0])
        assert 0.8 - 0.1 - W / 4 - 1e-9 <= length <= 0.8 - 0.1 + 1e-9
        assert pieces[0][0, 0] == pytest.approx(0.1) and np.all(pieces[0][:, 1] == 0.1)


@hsettings(max_examples=60, deadline=None)
@given(angle_deg=st.floats(1.0, 90.0), x0=st.floats(1.0, 9.0), side=st.sampled_from([-1.0, 1.0]))
def test_no_printed_contour_piece_crosses_a_line(angle_deg, x0, side):
    """A straight line across the contour at any angle (and the offset layer's neighbour half a width
    over): every piece printed keeps clear of it (shapely), and lies on the contour."""
    a = math.radians(angle_deg)
    across = np.array([[x0 - side * 2 * math.cos(a), 0.1 - 2 * math.sin(a)],
                       [x0 + side * 2 * math.cos(a), 0.1 + 2 * math.sin(a)]])
    pieces = sliver_contours([_line(0.2), across], [BOTTOM], STRIP_GRID, line_width=W, spacing=W, min_path=1.0)
    assert pieces
    for piece in pieces:
        assert shapely.distance(shapely.LineString(piece), shapely.LineString(across)) > 0.0
        assert np.all(piece[:, 1] == 0.1) and polyline_length(piece) >= 1.0


def test_a_closed_contour_stays_whole_or_is_cut_once_where_a_line_crosses_it():
    """A ring contour r = 1.9 in a 2 mm disk with a ring line half a width in: printed whole, closed.
    With a radial line across it too: one open piece (not two cut at the ring's seam) that leaves out
    the points within half a width of that line, whose band covers theirs (a gap of w, up to a
    quarter-width step more at each side)."""
    disk = D.disk(radius_mm=2.0)
    grid = _grid(disk)
    t = np.linspace(0.0, 2 * np.pi, 241)
    ring = np.column_stack([1.9 * np.cos(t), 1.9 * np.sin(t)])
    ring[-1] = ring[0]
    inner = np.column_stack([1.8 * np.cos(t), 1.8 * np.sin(t)])
    whole = sliver_contours([inner], [ring], grid, line_width=W, spacing=W, min_path=1.0)
    assert len(whole) == 1 and is_ring(whole[0]) and np.array_equal(whole[0], ring)
    radial = np.array([[1.5, 0.0], [2.0, 0.0]])
    cut = sliver_contours([inner, radial], [ring], grid, line_width=W, spacing=W, min_path=1.0)
    assert len(cut) == 1 and not is_ring(cut[0])
    gap = 2 * np.pi * 1.9 - polyline_length(cut[0])
    assert W - 1e-3 <= gap <= W + 2 * W / 4 + 1e-3


def _printed_share(toolpaths, layer, shape):
    """Independent of the rasteriser: the shape's share under the union of the layer's flat-capped bands
    (shapely)."""
    bands = [shapely.buffer(shapely.LineString(toolpaths.path(p)[:, :2]), W / 2, cap_style="flat")
             for p in np.flatnonzero(toolpaths.layer == layer)]
    return shapely.intersection(shapely.union_all(bands), shape).area / shape.area


def test_the_odd_layer_of_an_azimuthal_disk_prints_its_rim():
    """5 mm azimuthal disk, 2 layers at constant width: the odd layer's rings lie half a spacing inside
    layer 0's, and left the rim's 0.1 mm unprinted (95.8 % against 99.9 %). It now prints layer 0's rim
    ring again (r = 4.9 mm, closed, one path): its coverage is within 0.5 % of layer 0's (shapely areas; the
    rasteriser agrees), and its other rings still lie between layer 0's."""
    field = D.azimuthal(shape=D.disk(radius_mm=5.0))
    tp = slice_field(field, SliceSettings(layers=2))
    shares = [_printed_share(tp, k, field.shape) for k in (0, 1)]
    assert shares[1] >= shares[0] - 0.005, shares
    assert layer_metrics(tp, field, layer=1)["coverage"] >= 0.995
    odd = [tp.path(p)[:, :2] for p in np.flatnonzero(tp.layer == 1)]
    radius = [np.hypot(*line.T) for line in odd]
    # (a polygon of the inset rim: its chords come 0.4 um inside)
    rim = [k for k, r in enumerate(radius) if np.allclose(r, 4.9, atol=1e-3)]
    assert len(rim) == 1 and is_ring(odd[rim[0]])
    even = sorted(float(np.median(np.hypot(*tp.path(p)[:, :2].T))) for p in np.flatnonzero(tp.layer == 0))
    for k, r in enumerate(radius):
        if k != rim[0] and np.median(r) > 1.0:  # (the core's rings crowd the defect)
            assert min(abs(np.median(r) - e) for e in even) == pytest.approx(W / 2, abs=0.03)


@pytest.mark.parametrize("width, turn_rad", [(0.35, 0.0), (0.375, 0.0), (0.4, 0.0), (0.4, 0.2), (0.36, 1.0)])
def test_a_strip_with_no_room_for_the_offset_prints_layer_0_again(width, turn_rad):
    """A 10 mm strip along the director under two widths wide: the offset layer's one line prints half
    of layer 0's two lines' length, under 0.6 of it, so the odd layer repeats layer 0 (``offset_layer``).
    The contours added over its slivers counted in that length and kept an odd layer of both contours
    and a line between them (99 % coverage at 50-68 % overlap; review); at a ratio of 0.5 the float
    rounding of that tie decided (a 0.4 mm strip turned 0.2 rad: 99 / 49.5 %; review). Independent
    check: the odd layer's paths are layer 0's."""
    shape = affinity.rotate(D.rect(size_mm=(10.0, width)), turn_rad, origin=(0, 0), use_radians=True)
    field = D.uniform(shape=shape, angle_rad=turn_rad)
    tp = slice_field(field, SliceSettings(layers=2))
    even = [tp.path(p)[:, :2] for p in np.flatnonzero(tp.layer == 0)]
    odd = [tp.path(p)[:, :2] for p in np.flatnonzero(tp.layer == 1)]
    assert len(odd) == len(even) and all(np.array_equal(a, b) for a, b in zip(even, odd))


def test_an_odd_layer_line_the_contours_print_over_is_left_out():
    """An azimuthal annulus r = 0.96-1.33 mm (0.37 mm, under two widths): the odd layer's ring lies
    between both rims' contours, whose bands print all of its own: printed too it overlapped 62 %. Left
    out (``under_slivers``), the odd layer is the two rims: shapely overlap of the odd layer's bands
    (sum of band areas over their union, less 1) under 10 %, its coverage at least 99 %."""
    shape = D.disk(radius_mm=1.33).difference(D.disk(radius_mm=0.96))
    field = D.azimuthal(shape=shape)
    tp = slice_field(field, SliceSettings(layers=2))
    bands = [shapely.buffer(shapely.LineString(tp.path(p)[:, :2]), W / 2, cap_style="flat")
             for p in np.flatnonzero(tp.layer == 1)]
    union = shapely.union_all(bands)
    assert sum(b.area for b in bands) / union.area - 1.0 < 0.10
    assert shapely.intersection(union, shape).area / shape.area >= 0.99


def test_a_line_is_left_out_only_where_the_contours_print_over_all_of_it():
    """A contour piece along x = 0.1-5 mm at y = 0.1: a line 0.02 mm off it over x = 1-4 mm lies under it
    everywhere (its band 90 % printed at every point) and is left out. One 0.02 mm off from x = 1 to 5.5
    runs on past the piece for its last 0.5 mm, where nothing else prints its band: it stays, though its
    band is 80 % printed on the whole (a rule on that mean left it out). One half a width off stays too
    (its band half printed)."""
    piece = BOTTOM[BOTTOM[:, 0] <= 5.0 + 1e-9]
    under, past, beside = _line(0.12, 1.0, 4.0), _line(0.12, 1.0, 5.5), _line(0.2, 1.0, 4.0)
    assert under_slivers([under, past, beside], [piece], line_width=W) == [True, False, False]


def test_subdivided_gives_densify_points_and_flags_the_line_own_vertices():
    """``layers._subdivided`` repeats ``fill.densify``'s cut rule to know which points are the line's own
    vertices: the same points, and the flagged ones are exactly the input."""
    from icfprint.slicer.fill import densify
    from icfprint.slicer.layers import _subdivided

    line = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.33], [0.5, 0.4], [0.5, 0.4], [1.7, -0.2]])
    points, own = _subdivided(line, 0.05)
    assert np.array_equal(points, densify(line, 0.05)) and np.array_equal(points[own], line)
