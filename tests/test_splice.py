"""Splicing of facing line ends (``order.splice_facing_ends``).

Hand-built lines in a uniform field along x (so every straight line along x follows the director): the
expected joins and non-joins follow from the geometry alone. The integration test checks the sliced
radial disk, where the termination test cut lines in two, against the same geometric criterion,
measured independently of the splice's own code.
"""
import numpy as np
import pytest

from icfprint import director as D
from icfprint.slicer import SliceSettings, slice_field
from icfprint.slicer.fill import densify, polyline_length
from icfprint.slicer.grid import sample_field
from icfprint.slicer.order import SPLICE_TURN_DEG, splice_facing_ends

SPACING = 0.2


SHAPE = D.rect(size_mm=(6.0, 3.0))


@pytest.fixture(scope="module")
def grid():
    field = D.uniform(shape=SHAPE, angle_rad=0.0)
    return sample_field(field, cell_mm=0.025, margin_mm=0.4)


def _line(x0, x1, y):
    return densify(np.array([[x0, y], [x1, y]]), 0.05)


def _splice(lines, grid):
    return splice_facing_ends(lines, grid, SHAPE, spacing=SPACING, clearance_mm=0.45 * SPACING,
                              on_edge=0.1 + 2e-4)


def _max_turn_deg(line):
    d = np.diff(line, axis=0)
    return np.degrees(np.abs(np.arctan2(d[:, 1], d[:, 0]))).max()


def test_a_line_cut_by_the_termination_gap_is_joined_with_a_gentle_turn(grid):
    # two pieces of one line 0.11 mm apart (the termination distance), 0.03 mm out of line
    a, b = _line(0.5, 2.9, 1.5), _line(3.01, 5.5, 1.53)
    out = _splice([a, b], grid)
    assert len(out) == 1
    joined = out[0]
    # trimmed back so that the joining segment turns by at most SPLICE_TURN_DEG (1e-6 deg: rounding)
    assert _max_turn_deg(joined) <= SPLICE_TURN_DEG + 1e-6
    # it spans both pieces: it loses the two trims (each <= one spacing) and gains the joining segment,
    # which is no longer than trim + gap + trim (triangle inequality), so it is at most the gap between
    # the ends, hypot(0.11, 0.03) = 0.114 mm, longer than the pieces together
    assert joined[0] == pytest.approx(a[0]) and joined[-1] == pytest.approx(b[-1])
    total = polyline_length(a) + polyline_length(b)
    assert total - 2 * SPACING < polyline_length(joined) <= total + 0.12


def test_orientation_does_not_matter(grid):
    a, b = _line(0.5, 2.9, 1.5), _line(3.01, 5.5, 1.53)
    out = _splice([a[::-1], b[::-1]], grid)
    assert len(out) == 1
    assert {tuple(np.round(out[0][0], 9)), tuple(np.round(out[0][-1], 9))} == {
        tuple(np.round(a[0], 9)), tuple(np.round(b[-1], 9))}


@pytest.mark.parametrize("case, lines", [
    # neighbours: offset by a whole spacing, they are two lines, not one cut in two
    ("neighbours", [_line(0.5, 2.9, 1.5), _line(3.01, 5.5, 1.5 + SPACING)]),
    # same direction (end beside a start, like a serpentine's link): not facing
    ("not facing", [_line(0.5, 2.9, 1.5), _line(0.5, 2.9, 1.53)]),
    # too far apart along the line
    ("far", [_line(0.5, 2.5, 1.5), _line(3.0, 5.5, 1.5)]),
])
def test_ends_that_are_not_one_cut_line_stay_apart(grid, case, lines):
    assert len(_splice(lines, grid)) == 2, case


def test_lines_at_an_angle_are_not_joined_by_a_kink(grid):
    # 20 deg apart, ends overlapping by 0.04 mm: the trim is worked out for parallel lines, and the join
    # turned by 20.5 deg before the turn was checked on the trimmed ends (a review found a 69.5 deg
    # zig-zag in a sliced pattern)
    a = _line(0.5, 3.0, 1.5)
    end, angle = np.array([2.96, 1.52]), np.radians(20.0)
    b = densify(np.array([end + 2.5 * np.array([np.cos(angle), np.sin(angle)]), end]), 0.05)
    assert len(_splice([a, b], grid)) == 2


def test_a_line_in_between_blocks_the_join(grid):
    a, b = _line(0.5, 2.9, 1.5), _line(3.05, 5.5, 1.5)
    across = densify(np.array([[2.97, 0.5], [2.97, 2.5]]), 0.05)  # runs through the gap
    assert len(_splice([a, b, across], grid)) == 3


@pytest.mark.parametrize("own", [True, False])
def test_a_segment_across_the_gap_blocks_the_join_between_its_vertices(grid, own):
    """A line crossing the gap with vertices 0.1 mm either side of the join (beyond the 0.09 mm vertex
    clearance) must block it, whether it is a third line or the far leg of one of the two lines being
    joined (a hairpin: its own lines' segments near the joined end are the only ones a chord may touch;
    review of the fifteenth pass). Without the test the spliced path crossed itself."""
    from shapely.geometry import LineString

    leg = np.column_stack([np.full(12, 3.0), np.linspace(2.6, 0.4, 12)])  # vertices at y = 1.6, 1.4
    b = _line(3.1, 5.5, 1.5)
    if own:  # down the leg, back along y = 0.4 and up to the gap: the hairpin ends at (2.9, 1.5)
        a = np.vstack([leg, densify(np.array([[2.6, 0.4], [2.6, 1.5], [2.9, 1.5]]), 0.2)])
        assert LineString(a).is_simple
        lines = [a, b]
    else:
        lines = [_line(0.5, 2.9, 1.5), b, leg]
    out = _splice(lines, grid)
    assert len(out) == len(lines)
    assert all(LineString(l).is_simple for l in out)


@pytest.mark.parametrize("y", [0.0, 0.1])
def test_ends_on_the_boundary_are_not_joined(grid, y):
    # both ends on the edge y = 0 of the rectangle (facing along it), or half a width from it (where a
    # line stopped by the edge ends; the joining segment could cross a small hole there)
    a = densify(np.array([[0.5, y], [2.9, y]]), 0.05)
    b = densify(np.array([[3.0, y], [5.5, y]]), 0.05)
    assert len(_splice([a, b], grid)) == 2


def test_a_line_is_never_joined_into_a_ring(grid):
    # a hairpin whose two ends face each other across a small gap
    ring = densify(np.array([[2.0, 1.5], [1.0, 1.5], [1.0, 2.0], [3.0, 2.0], [3.0, 1.5], [2.1, 1.5]]), 0.05)
    out = _splice([ring], grid)
    assert len(out) == 1 and np.array_equal(out[0], ring)


def _facing_pairs(toolpaths, field, spacing):
    """Interior end pairs of different paths within 0.75 spacing of each other, facing (headings opposite
    within 30 deg) and out of line by under 0.3 spacing: lines cut in two."""
    import shapely

    ends, heads, owner = [], [], []
    for p in range(toolpaths.n_paths):
        pts = toolpaths.path(p)[:, :2]
        for end, inner in ((0, min(2, len(pts) - 1)), (-1, max(len(pts) - 3, 0))):
            h = pts[end] - pts[inner]
            ends.append(pts[end])
            heads.append(h / np.linalg.norm(h))
            owner.append(p)
    ends, heads, owner = np.array(ends), np.array(heads), np.array(owner)
    interior = shapely.distance(field.shape.boundary, shapely.points(ends)) > 0.01
    count = 0
    for i in range(len(ends)):
        for j in range(i + 1, len(ends)):
            if owner[i] == owner[j] or not (interior[i] and interior[j]):
                continue
            gap = ends[j] - ends[i]
            sideways = abs(heads[i][0] * gap[1] - heads[i][1] * gap[0])
            if (np.hypot(*gap) < 0.75 * spacing and heads[i] @ heads[j] < -np.cos(np.radians(30))
                    and sideways < 0.3 * spacing):
                count += 1
    return count


def test_the_radial_disk_has_almost_no_line_cut_in_two():
    # without the splice this criterion finds 34 pairs (0.8 of the disk's 1.2 % holes were within
    # 0.15 mm of a line end), with it 0; one or two that the clearance or trim limit refuse may remain.
    # At variable width the disk prints as the radial fan, whose three core rays start at the centre
    # and each faces the opposite ray of the next level, 0.069 mm out: those three pairs stay (a link
    # there would pass within the clearance of the other core rays' ends; the fan's rays meet at the
    # centre by design), and nothing else faces
    field = D.radial(shape=D.disk(radius_mm=5.0))
    tp = slice_field(field, SliceSettings(variable_width=True))
    assert _facing_pairs(tp, field, 0.2) <= 3


def test_variable_width_joins_a_line_cut_in_two_where_its_neighbours_pinch_it():
    """A fuzz helper's swelling S- fold, 3.33 x 22.91 mm at variable width: along the rows where lines end,
    a line stopped where its two neighbours pinch it and a new one started past the pinch in its track,
    66 pairs of facing ends (two ends and a pinhole each), because the join kept the constant-width
    clearance. With variable width the bands narrow to the narrowest width there and may just touch: the
    join's clearance is half of it, and the pairs are joined (this test's count: 63 -> 2; 293 -> 253
    paths)."""
    from icfprint.folds import fold_template
    from icfprint.materials import PRESETS
    from icfprint.slicer import slice_quality
    from icfprint.slicer import splice_clearance_mm

    field = fold_template(fold_type="S-", width_mm=3.33, length_mm=22.91, material=PRESETS["swelling"], layers=1,
                          layer_height_mm=0.1).field
    s = SliceSettings(variable_width=True)
    assert splice_clearance_mm(s) == pytest.approx(0.5 * s.width_range[0] * s.line_width_mm)
    tp = slice_field(field, s)
    assert _facing_pairs(tp, field, 0.2) <= 6
    q = slice_quality(tp, field)
    assert q["coverage"] >= 0.995 and q["overlap"] <= 0.03  # measured 99.60 / 2.75 % (before: 99.39 / 2.92)
