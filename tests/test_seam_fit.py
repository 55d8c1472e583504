"""The seam fit of variable widths (``spacing.seam_fitted_widths``) against an exact tiling.

Independent reference: straight parallel lines placed so that chosen widths tile a rectangle exactly
(each line half its width from its neighbour's band, the outer bands reaching the walls). The midpoint
rule (width = half the distance to each neighbour, summed) misses that tiling wherever the spacing does
not vary linearly; the fit, with a negligible prior, must recover the chosen widths.
"""
import numpy as np
import pytest

from icfprint import director as D
from icfprint.slicer.fill import densify
from icfprint.slicer.grid import sample_field
from icfprint.slicer.spacing import half_extents, seam_fitted_widths

HEIGHT = 3.0


def _tiling(widths):
    """x of lines whose bands of ``widths`` tile [0, total] exactly, and total."""
    x = np.empty(len(widths))
    x[0] = widths[0] / 2
    for k in range(1, len(widths)):
        x[k] = x[k - 1] + (widths[k - 1] + widths[k]) / 2
    return x, x[-1] + widths[-1] / 2


def _setup(chosen):
    x, total = _tiling(chosen)
    field = D.uniform(shape=D.rect(size_mm=(total, HEIGHT)), angle_rad=np.pi / 2)
    grid = sample_field(field, cell_mm=0.01, margin_mm=0.4)
    lines = [densify(np.array([[xk, 0.3], [xk, HEIGHT - 0.3]]), 0.05) for xk in x]
    ext = half_extents(lines, grid, spacing=0.2, cap=0.3)
    midpoint = [el + er for el, er in ext]
    return lines, grid, ext, midpoint


# widths alternating in a way the midpoint rule cannot see (the spacing's second difference is large)
CHOSEN = np.array([0.2, 0.16, 0.24, 0.18, 0.26, 0.2, 0.14, 0.22, 0.2])


def _seam_mismatch(x, widths):
    """Mean |gap| between neighbouring bands, and at the walls (mm)."""
    gaps = np.diff(x) - (widths[:-1] + widths[1:]) / 2
    return np.abs(gaps).mean()


def test_fit_recovers_an_exact_tiling():
    lines, grid, ext, midpoint = _setup(CHOSEN)
    x = np.array([l[0, 0] for l in lines])
    mid = np.array([np.median(w) for w in midpoint])
    fitted = seam_fitted_widths(lines, midpoint, ext, grid, spacing=0.2, cap=0.3, outside_tolerance=0.0,
                                width_limits=(0.05, 0.5), prior_weight=1e-4)
    got = np.array([np.median(w) for w in fitted])
    # The midpoint rule is off by up to 0.03 mm here; the fit recovers the tiling to the probe's
    # bisection resolution (cap / 8 / 2^5 ~ 1 um on each half-extent) plus the small prior's pull.
    assert np.abs(mid - CHOSEN).max() > 0.02
    assert np.abs(got - CHOSEN).max() < 3e-3
    assert _seam_mismatch(x, got) < 0.1 * _seam_mismatch(x, mid)
    # every vertex of a line gets the same width (the field and the lines are uniform along y)
    assert max(np.ptp(w) for w in fitted) < 1e-3


def test_seam_overlap_makes_every_interior_seam_overlap_by_it():
    """With ``seam_overlap`` the fit tiles with every pair of neighbouring bands overlapping by that much
    (10 um here, to be seen above the probes' micrometre) and the outer bands still just reaching the
    walls: the same exact reference, each interior gap -overlap instead of 0."""
    overlap = 0.01
    lines, grid, ext, midpoint = _setup(CHOSEN)
    x = np.array([l[0, 0] for l in lines])
    fitted = seam_fitted_widths(lines, midpoint, ext, grid, spacing=0.2, cap=0.3, outside_tolerance=0.0,
                                width_limits=(0.05, 0.5), prior_weight=1e-4, seam_overlap=overlap)
    got = np.array([np.median(w) for w in fitted])
    gaps = np.diff(x) - (got[:-1] + got[1:]) / 2
    assert np.abs(gaps + overlap).max() < 2e-3
    assert abs(got[0] / 2 - x[0]) < 2e-3  # the wall: reached, not overlapped
    _, total = _tiling(CHOSEN)
    assert abs(total - x[-1] - got[-1] / 2) < 2e-3


def test_default_prior_still_shrinks_the_mismatch_and_respects_the_range():
    lines, grid, ext, midpoint = _setup(CHOSEN)
    x = np.array([l[0, 0] for l in lines])
    mid = np.array([np.median(w) for w in midpoint])
    fitted = seam_fitted_widths(lines, midpoint, ext, grid, spacing=0.2, cap=0.3, outside_tolerance=0.0,
                                width_limits=(0.12, 0.28))
    got = np.array([np.median(w) for w in fitted])
    assert _seam_mismatch(x, got) < 0.5 * _seam_mismatch(x, mid)
    assert min(w.min() for w in fitted) >= 0.12 and max(w.max() for w in fitted) <= 0.28


def test_linear_spacing_keeps_the_midpoint_widths():
    """Where the spacing varies linearly the midpoint rule already tiles; the fit must not move it."""
    chosen = np.linspace(0.15, 0.25, 9)
    x, _ = _tiling(chosen)
    lines, grid, ext, midpoint = _setup(chosen)
    fitted = seam_fitted_widths(lines, midpoint, ext, grid, spacing=0.2, cap=0.3, outside_tolerance=0.0,
                                width_limits=(0.05, 0.5))
    interior = slice(1, -1)  # the outer lines' midpoint widths are set by the walls
    got = np.array([np.median(w) for w in fitted])[interior]
    mid = np.array([np.median(w) for w in midpoint])[interior]
    assert got == pytest.approx(mid, abs=2e-3)


def test_no_lines():
    grid = sample_field(D.uniform(shape=D.rect(size_mm=(1, 1)), angle_rad=0.0), cell_mm=0.05, margin_mm=0.2)
    assert seam_fitted_widths([], [], [], grid, spacing=0.2, cap=0.3, outside_tolerance=0.0,
                              width_limits=(0.1, 0.3)) == []


def test_fit_recovers_the_tiling_of_a_tilted_neighbour():
    """Two lines at 6 deg with bands that tile a wedge exactly: A at x = 0.1 beside the wall x = 0
    (width 0.2), B tilted, its band's left edge the vertical x = 0.2 and its right edge the other wall.
    Then w_B = 2 (x_B - 0.2) / cos(6 deg) grows along B, so the fit must use the cos factor, read B's width
    at the seam's foot (t) and reach the walls along the normals. Reference: that construction."""
    theta = np.radians(6.0)
    normal_b = np.array([np.cos(theta), -np.sin(theta)])  # B's right-hand normal

    def x_b(y):
        return 0.33 + (y - 0.5) * np.tan(theta)

    ends = np.array([[x_b(0.0), 0.0], [x_b(3.0), 3.0]])
    right_wall = ends + (((ends[:, 0] - 0.2) / np.cos(theta))[:, None] * normal_b)
    shape = D.polygon(points_mm=[(0.0, 0.0), tuple(right_wall[0]), tuple(right_wall[1]), (0.0, 3.0)])
    grid = sample_field(D.uniform(shape=shape, angle_rad=np.pi / 2), cell_mm=0.01, margin_mm=0.4)
    a_line = densify(np.array([[0.1, 0.5], [0.1, 2.5]]), 0.05)
    b_line = densify(np.array([[x_b(0.5), 0.5], [x_b(2.5), 2.5]]), 0.05)
    lines = [a_line, b_line]
    ext = half_extents(lines, grid, spacing=0.2, cap=0.6)
    midpoint = [el + er for el, er in ext]
    fitted = seam_fitted_widths(lines, midpoint, ext, grid, spacing=0.2, cap=0.6, outside_tolerance=0.0,
                                width_limits=(0.01, 2.0), prior_weight=1e-4, smooth_weight=1e-4)
    exact = [np.full(len(a_line), 0.2), 2.0 * (b_line[:, 0] - 0.2) / np.cos(theta)]
    for line, got, want, mid in zip(lines, fitted, exact, midpoint):
        inner = (line[:, 1] > 0.8) & (line[:, 1] < 2.2)  # away from the flat line ends
        assert np.abs(mid[inner] - want[inner]).max() > 0.02  # the midpoint rule is far off here
        # 3 um: the half-extents' bisection (cap / 256 = 2.3 um) and reading B's width at the free space's
        # end rather than at the seam (off by (e - w/2) sin 6 deg along B: ~2 um of its width)
        assert np.abs(got[inner] - want[inner]).max() < 3e-3


def test_outside_tolerance_is_not_printed_beyond_the_edge():
    """The free space to an edge includes the probe's tolerance beyond it; the band must stop at the edge.
    Same exact tiling as above with a 0.01 mm tolerance: the outer widths must still reach the walls."""
    lines, grid, _, _ = _setup(CHOSEN)
    tol = 0.01
    ext = half_extents(lines, grid, spacing=0.2, cap=0.3, outside_tolerance=tol)
    midpoint = [el + er for el, er in ext]
    fitted = seam_fitted_widths(lines, midpoint, ext, grid, spacing=0.2, cap=0.3, outside_tolerance=tol,
                                width_limits=(0.05, 0.5), prior_weight=1e-4)
    got = np.array([np.median(w) for w in fitted])
    assert np.abs(got - CHOSEN).max() < 3e-3


def test_widths_are_clipped_to_the_range():
    lines, grid, ext, midpoint = _setup(CHOSEN)
    fitted = seam_fitted_widths(lines, midpoint, ext, grid, spacing=0.2, cap=0.3, outside_tolerance=0.0,
                                width_limits=(0.17, 0.23))
    widths = np.concatenate(fitted)
    assert widths.min() == 0.17 and widths.max() == 0.23  # CHOSEN spans 0.14..0.26: both limits bite


@pytest.mark.parametrize("angle_deg", [60.0, 25.0])
def test_recentred_end_slides_back_onto_the_edge(angle_deg):
    """A line meeting the edge x = 0 at angle theta, recentred by 0.013 mm along its normal (as the
    S- fold's short-side ends were): its end is slid along its own tangent back onto the edge, i.e. to
    the point where the shifted line crosses x = 0 (closed form: the shifted line's x = 0 crossing), a
    normal shift of s needing s / tan(theta) along the tangent (0.028 mm at 25 deg). An end that was
    not on the edge stays where recentring put it."""
    from icfprint.slicer.spacing import keep_ends_on_boundary

    field = D.uniform(shape=D.rect(size_mm=(4.0, 4.0)), angle_rad=0.0)
    grid = sample_field(field, cell_mm=0.05, margin_mm=0.4)
    theta = np.radians(angle_deg)
    direction = np.array([np.cos(theta), np.sin(theta)])  # from the edge point (0, 1) into the shape
    before = np.array([0.0, 1.0]) + np.linspace(0.0, 1.0, 11)[:, None] * direction
    normal = np.array([-direction[1], direction[0]])
    after = before - 0.013 * normal  # shifted towards +x: the end leaves the edge, 0.013 / sin(theta) inside
    out = keep_ends_on_boundary([before], [after], grid, reach=0.2, on_edge=2e-4)[0]
    crossing_t = -after[0, 0] / direction[0]  # along the line: after[0] + t direction has x = 0
    expected = after[0] + crossing_t * direction
    assert np.allclose(out[0], expected, atol=1e-9)
    assert np.array_equal(out[1:], after[1:])  # the inner end (not on the edge) and the rest unchanged


def test_end_is_not_slid_back_past_its_neighbour_vertex():
    """A line at 10 deg to the edge x = 0 (80 deg to the x axis) shifted 0.02 mm along its normal, out of
    the shape: back onto the edge is 0.02 cos(10 deg) / sin(10 deg) = 0.11 mm inwards along the tangent,
    more than the 0.1 mm end segment: sliding there would fold the line over itself (the first segment
    reversed), so such an end stays where recentring put it."""
    from icfprint.slicer.spacing import keep_ends_on_boundary

    field = D.uniform(shape=D.rect(size_mm=(4.0, 4.0)), angle_rad=0.0)
    grid = sample_field(field, cell_mm=0.05, margin_mm=0.4)
    theta = np.radians(80.0)
    direction = np.array([np.cos(theta), np.sin(theta)])
    before = np.array([0.0, 1.0]) + np.linspace(0.0, 1.0, 11)[:, None] * direction  # 0.1 mm segments
    normal = np.array([-direction[1], direction[0]])
    after = before + 0.02 * normal  # the end leaves the shape: back onto the edge is inwards, 0.11 mm
    out = keep_ends_on_boundary([before], [after], grid, reach=0.2, on_edge=2e-4)[0]
    assert np.array_equal(out, after)
    assert np.dot(out[1] - out[0], direction) > 0.0


def test_recentring_moves_less_near_ends_and_on_tight_bends():
    """``recentre`` limits (variable width): 0.5 spacing in the open, 0.1 within two spacings of an end,
    and at most 0.05 x the radius of curvature (not below the end limit). Independent: the shifts are
    read back as distances between the vertices before and after."""
    from icfprint.slicer.spacing import recentre

    spacing = 0.2
    straight = densify(np.array([[0.0, 0.0], [3.0, 0.0]]), 0.05)
    # free space 0.3 mm more on the left everywhere: the unlimited move is 0.15 mm
    ext = [(np.full(len(straight), 0.4), np.full(len(straight), 0.1))]
    moved = recentre([straight], ext, fraction=1.0, smooth_vertices=0.0, max_shift=0.5 * spacing,
                     end_shift=0.1 * spacing, end_length=2.0 * spacing, curvature_shift=0.05)[0]
    shift = np.linalg.norm(moved - straight, axis=1)
    middle = (straight[:, 0] > 0.5) & (straight[:, 0] < 2.5)
    near_end = (straight[:, 0] < 0.35) | (straight[:, 0] > 2.65)
    assert np.allclose(shift[middle], 0.1) and np.allclose(shift[near_end], 0.02)
    # a 0.6 mm radius arc: 0.05 x 0.6 = 0.03 mm in the middle
    angle = np.linspace(0.0, np.pi, 200)
    arc = 0.6 * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    ext = [(np.full(len(arc), 0.4), np.full(len(arc), 0.1))]
    moved = recentre([arc], ext, fraction=1.0, smooth_vertices=0.0, max_shift=0.5 * spacing,
                     end_shift=0.1 * spacing, end_length=2.0 * spacing, curvature_shift=0.05)[0]
    shift = np.linalg.norm(moved - arc, axis=1)
    assert np.allclose(shift[90:110], 0.03, rtol=1e-3)


def test_variable_width_keeps_the_direction_of_lines_ending_on_an_edge():
    """On the arc strip's bottom edge psi' is infinite: the traced lines' last segments there run 5-9 deg
    off the edge's normal, so a probe across a line's end vertex left the shape within 0.06 mm on one
    side. That end read 0.063 mm of free space for 0.1, recentring moved it by a third of the
    difference, and the lines' last 0.1 mm ran at 3.75 deg to the director (length-weighted), against
    1.4 deg as traced (the trace's own step there). An end on the boundary now takes the free space of
    the vertex next to it (``half_extents``): 1.85 deg. Bound 2.5: between the two. (The ends as
    recentred, not moved past the edge: ``end_overshoot = 0``.)"""
    from icfprint.director import wrap_line_angle
    from icfprint.slicer import SliceSettings, slice_field

    field = D.arc_strip(length_mm=10.0, width_mm=2.0)
    tp = slice_field(field, SliceSettings(variable_width=True, end_overshoot=0.0))
    errors, lengths = [], []
    for p in range(tp.n_paths):
        xy = tp.path(p)[:, :2]
        a, b = xy[:-1], xy[1:]
        mid, d = 0.5 * (a + b), b - a
        low = mid[:, 1] < 0.1
        errors.append(np.abs(wrap_line_angle(np.arctan2(d[low, 1], d[low, 0]) - field.angle(mid[low, 0], mid[low, 1]))))
        lengths.append(np.hypot(d[low, 0], d[low, 1]))
    errors, lengths = np.concatenate(errors), np.concatenate(lengths)
    assert lengths.sum() > 4.0  # about 50 lines end on the bottom edge
    assert np.degrees(np.sum(errors * lengths) / lengths.sum()) < 2.5
