"""The radial fan (variable width on a +1 splay defect): centre detection, the tiling of its bands, the
levels, the error floor it is planned by, and the printed result against the issue's targets."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import assume, example, given, settings as hsettings, strategies as st
from shapely.geometry import LineString

from icfprint import director as D
from icfprint.slicer import SliceSettings, fan_centre, sample_field, slice_field, slice_quality
from icfprint.slicer.fan import (WIDTH_STEP_MM, Fan, band_width, fan_error_floor, fan_levels, nearest_started,
                                 plan_fan, radial_centre, ray_pieces, ray_starts, ray_widths)
from test_slicer import SHORT_PATH_END_TOL, _crossing_path_pairs, _short_paths_touch_boundary

LO, HI = 0.12, 0.28  # the default width range at 0.2 mm lines


def _grid(field):
    return sample_field(field, cell_mm=0.05, margin_mm=0.4)  # as slice_layer samples it at 0.2 mm


@pytest.mark.parametrize("shape, centre", [
    (D.disk(radius_mm=5.0), (0.0, 0.0)),
    (shapely.box(-3.0, -4.0, 7.0, 6.0), (0.0, 0.0)),
    (shapely.box(3.0, -2.0, 8.0, 2.0), (0.0, 0.0)),  # the centre outside the shape
    (D.disk(radius_mm=3.0, centre_mm=(1.0, 2.0)), (0.5, 1.7)),
])
def test_radial_centre_is_found_in_any_shape(shape, centre):
    found = radial_centre(_grid(D.radial(shape=shape, centre_mm=centre)))
    assert found == pytest.approx(centre, abs=1e-9)


def test_radial_centre_moves_with_the_pattern():
    moved = D.rigid_transform(D.radial(shape=D.disk(radius_mm=2.0), centre_mm=(0.3, 0.0)),
                              angle_rad=0.7, offset_mm=(5.0, -2.0))
    c, s = math.cos(0.7), math.sin(0.7)
    assert radial_centre(_grid(moved)) == pytest.approx((5.0 + 0.3 * c, -2.0 + 0.3 * s), abs=1e-9)


def _custom(angle, shape):
    return D.DirectorField(regions=(D.DirectorRegion(polygon=shape, angle=angle, label="custom"),), name="custom")


@pytest.mark.parametrize("make", [
    lambda: D.azimuthal(shape=D.disk(radius_mm=5.0)),
    lambda: D.uniform(shape=D.disk(radius_mm=5.0), angle_rad=0.3),
    lambda: D.arc_strip(length_mm=10.0, width_mm=2.0),
    # spirals: 0.1 and 0.003 rad off radial everywhere (the tolerance is a mean of 0.1 deg, 0.0017 rad)
    lambda: _custom(lambda x, y: np.arctan2(y, x) + 0.1, D.disk(radius_mm=5.0)),
    lambda: _custom(lambda x, y: np.arctan2(y, x) + 0.003, D.disk(radius_mm=5.0)),
    # radial but for a 1.5 mm square turned 90 deg on a disk of radius 40 mm: 0.04 deg on average, but
    # 90 deg off beyond the core (review)
    lambda: _custom(lambda x, y: np.where((np.abs(x - 20.0) < 0.75) & (np.abs(y) < 0.75), 0.5 * np.pi,
                                          np.arctan2(y, x)), D.disk(radius_mm=40.0)),
    # radial but for a 0.4 mm square turned 90 deg: 0.35 deg on average over the disk
    lambda: _custom(lambda x, y: np.where((np.abs(x - 3.0) < 0.2) & (np.abs(y) < 0.2), 0.5 * np.pi, np.arctan2(y, x)),
                    D.disk(radius_mm=5.0)),
    # radial at 0.5 mm pixel centres, interpolated between them: 0.22 deg off on average
    lambda: D.from_grid(theta=np.arctan2(*np.meshgrid(np.linspace(-4.75, 4.75, 20), np.linspace(-4.75, 4.75, 20),
                                                      indexing="xy")[::-1]).T,
                        mask=np.ones((20, 20), bool), pixel_mm=0.5, origin_mm=(-4.75, -4.75)),
])
def test_radial_centre_is_none_for_fields_that_are_not_radial(make):
    assert radial_centre(_grid(make())) is None


def _pixel_radial_disk(pixel_mm, centre=(0.0, 0.0), radius=5.0):
    """A radial disk as a grid pattern: theta at pixel centres, the mask the pixels within the radius."""
    n = int(round(2.0 * radius / pixel_mm)) + 2
    c = (np.arange(n) - 0.5 * (n - 1)) * pixel_mm
    x, y = np.meshgrid(c, c, indexing="ij")
    return D.from_grid(theta=np.arctan2(y - centre[1], x - centre[0]), mask=x ** 2 + y ** 2 <= radius ** 2,
                       pixel_mm=pixel_mm, origin_mm=(c[0], c[0]))


@pytest.mark.parametrize("make, centre", [
    # radial but for a 1e-4 rad ripple, and a spiral 0.001 rad (0.057 deg) off radial: within the mean
    (lambda: _custom(lambda x, y: np.arctan2(y, x) + 1e-4 * np.sin(3.0 * x), D.disk(radius_mm=5.0)), (0.0, 0.0)),
    (lambda: _custom(lambda x, y: np.arctan2(y, x) + 0.001, D.disk(radius_mm=5.0)), (0.0, 0.0)),
    # radial disks from pixels, interpolated between them: 0.014-0.06 deg off on average
    (lambda: _pixel_radial_disk(0.1), (0.0, 0.0)),
    (lambda: _pixel_radial_disk(0.2, centre=(0.3, 0.17)), (0.3, 0.17)),
])
def test_radial_centre_is_found_for_fields_radial_to_a_small_mean_deviation(make, centre):
    """The fitted centre of a field within the tolerance's mean deviation of radial (a pixel pattern's
    interpolation moves it 0.1-0.5 um: the fit weighs every inside cell alike)."""
    assert radial_centre(_grid(make())) == pytest.approx(centre, abs=2e-3)


def test_a_pixel_pattern_radial_about_its_corner_has_its_centre_on_the_corner():
    """A 6 mm square radial about its corner, from 0.1 mm pixels: the fitted centre lands micrometres off
    the corner (review: 2.9 um outside), and is put on it (``_onto_a_near_edge``), so the square prints
    as the fan an analytic corner field does (measured 99.64 / 2.07 / 0.79 against its streamlines'
    99.39 / 2.40 / 1.12)."""
    px = 0.1
    k = np.arange(70)  # pixel centres at -0.5 + 0.1 k mm; the mask's pixels k = 5..65 are 0..6 mm
    i, j = np.meshgrid(k, k, indexing="ij")
    x, y = -0.5 + px * i, -0.5 + px * j
    corner = (-0.5 * px, -0.5 * px)  # the mask's corner: pixel squares reach half a pixel past their centres
    inside = (i >= 5) & (i <= 65) & (j >= 5) & (j <= 65)
    field = D.from_grid(theta=np.arctan2(y - corner[1], x - corner[0]), mask=inside, pixel_mm=px, origin_mm=(-0.5, -0.5))
    settings = SliceSettings(variable_width=True)
    assert fan_centre(field, _grid(field), settings) == pytest.approx(corner, abs=1e-12)
    q = slice_quality(slice_field(field, settings), field, line_width_mm=0.2)
    assert q["method"] == "radial fan"


def test_a_radial_disk_loaded_from_pixels_prints_as_the_analytic_disk_does():
    """A radial pattern from a grid file (0.1 mm pixels, r = 5 mm) is printed as a fan and meets issue 6's
    variable-width targets on the report's raster, which scores the rays against the grid's own
    interpolated director (measured 99.78 / 0.26 / 0.96; its streamlines 99.32 / 3.09 / 1.41, the analytic
    disk's fan 99.83 / 0.28 / 0.96)."""
    field = _pixel_radial_disk(0.1)
    tp = slice_field(field, SliceSettings(variable_width=True))
    q = slice_quality(tp, field, line_width_mm=0.2)
    assert q["method"] == "radial fan"
    assert q["coverage"] >= 0.995 and q["overlap"] <= 0.02 and q["angle_error_deg"] <= 1.0, q
    assert q["min_path_mm"] >= 1.0


@pytest.mark.parametrize("rays", [3, 6, 48, 192])
def test_bands_of_evenly_spread_rays_meet_on_the_bisectors(rays):
    """Independent geometry: the corner of ray 0's band at radius r (half the width along its normal)
    lies on the bisector between ray 0 and ray 1, so neighbouring bands abut with neither gap nor
    overlap."""
    for r in (0.1, 1.0, 4.0):
        corner = np.array([r, 0.5 * float(band_width(r, rays))])
        bisector = np.array([math.cos(math.pi / rays), math.sin(math.pi / rays)])
        assert abs(corner[0] * bisector[1] - corner[1] * bisector[0]) < 1e-12  # cross product: on the line


def test_each_level_starts_where_the_coarser_bands_are_twice_the_narrowest():
    counts, starts = fan_levels(192, LO)
    assert counts == (192, 96, 48, 24, 12, 6, 3)
    assert starts[-1] == 0.0 and all(a > b for a, b in zip(starts, starts[1:]))
    for k in range(len(counts) - 1):
        assert float(band_width(starts[k], counts[k + 1])) == pytest.approx(2 * LO, rel=1e-12)
        # the new level's bands: tan(x) = tan(2x) (1 - tan^2 x) / 2, a little under the narrowest
        fine = float(band_width(starts[k], counts[k]))
        assert LO * (1.0 - math.tan(math.pi / counts[k]) ** 2) - 1e-12 <= fine <= LO


def test_each_ray_belongs_to_the_coarsest_level_holding_it():
    counts, starts = fan_levels(40, LO)  # 40, 20, 10, 5
    fan = Fan(centre=(0.0, 0.0), level_counts=counts, start_radii=starts)
    # level k holds the rays j with 2^k | j: 40 (all), 20 (even), 10 (j % 4 == 0), 5 (j % 8 == 0)
    assert [fan.level_of(j) for j in (0, 8, 5, 10, 20, 2, 1)] == [3, 3, 0, 1, 2, 1, 0]
    assert fan.level_starts()[[0, 8, 5, 10]].tolist() == [0.0, 0.0, starts[0], starts[1]]


@pytest.mark.parametrize("shape, centre", [
    (D.disk(radius_mm=5.0), (0.0, 0.0)),
    (shapely.box(-3.0, -4.0, 7.0, 6.0), (0.5, 0.2)),
])
def test_fan_error_floor_matches_a_direct_integration(shape, centre):
    """Against the mean over a 0.01 mm grid of points in the shape of tan(pi / n(r)) / 2, n(r) the rays
    present at the point's radius: the grid sum's error is of the order of a cell over the shape's size
    (0.01 / 5), so 0.5 % is ample."""
    fan = plan_fan(shape, centre, narrowest=LO, widest=HI, min_path=1.0, shortest=0.2)
    x0, y0, x1, y1 = shape.bounds
    x, y = np.meshgrid(np.arange(x0, x1, 0.01) + 0.005, np.arange(y0, y1, 0.01) + 0.005)
    x, y = x.ravel(), y.ravel()
    keep = shapely.contains_xy(shape, x, y)
    r = np.hypot(x[keep] - centre[0], y[keep] - centre[1])
    # rays present at r: those of the finest level whose start radius r has passed (levels fine to coarse)
    n = np.full(len(r), fan.level_counts[-1])
    for count, start in zip(fan.level_counts[::-1], fan.start_radii[::-1]):
        n = np.where(r >= start, count, n)
    direct = np.mean(np.where(n > 2, 0.5 * np.tan(np.pi / n), 0.25 * np.pi))
    assert fan_error_floor(shape, centre, fan.level_counts, fan.start_radii) == pytest.approx(direct, rel=5e-3)


def test_the_planned_fan_on_a_disk_is_near_its_closed_form_optimum():
    """A disk of radius R centred on the defect, top level from x R: floor (w_lo / 4R)(1 + 2 x^2) / x for
    small angles, least at x = 1 / sqrt 2: w_lo / (sqrt 2 R) = 0.97 deg at 0.12 mm, R = 5 mm. The planned
    (whole) ray count lands within 1 % of it, and no allowed count does better."""
    shape = D.disk(radius_mm=5.0)
    fan = plan_fan(shape, (0.0, 0.0), narrowest=LO, widest=HI, min_path=1.0, shortest=0.2)
    best = LO / (math.sqrt(2.0) * 5.0)
    floor = fan_error_floor(shape, (0.0, 0.0), fan.level_counts, fan.start_radii)
    assert floor == pytest.approx(best, rel=0.01)
    for n in range(112, 262):
        counts, starts = fan_levels(n, LO)
        if counts[-1] <= 7 and band_width(5.0, n) <= HI:
            assert fan_error_floor(shape, (0.0, 0.0), counts, starts) >= floor - 1e-15


@pytest.mark.parametrize("case", ["mixed", "sparse"])
def test_ray_widths_reach_the_bisectors_to_the_nearest_started_rays(case):
    """Against a brute-force scan: at each radius, the angle to the first ray on either side that has
    started there (within half the fan; none: the widest width); the band reaches the bisector on both
    sides, r (tan(g_l / 2) + tan(g_r / 2)). "sparse": only two rays started, so most rays see no
    neighbour within half the fan on one side."""
    rng = np.random.default_rng(3)
    n, widest = 24, 10.0
    if case == "mixed":
        starts = rng.uniform(0.0, 3.0, n)
        starts[::6] = 0.0
    else:
        starts = np.full(n, 50.0)
        starts[[0, 1]] = 0.0
    radii = np.linspace(0.05, 4.0, 40)
    for ray in range(n):
        expected = []
        for r in radii:
            reach = 0.0
            for step in (-1, 1):
                d = next((d for d in range(1, n // 2 + 1) if starts[(ray + step * d) % n] <= r), None)
                reach += np.inf if d is None else r * math.tan(math.pi * d / n)
            expected.append(min(reach, widest))
        got = ray_widths(radii, nearest_started(starts, ray), n, narrowest=0.0, widest=widest)
        assert got == pytest.approx(np.array(expected), rel=1e-12)


def test_new_rays_near_the_edge_are_left_out_or_started_early():
    """A 2 mm disk, 80 rays: the 40 outer rays would start at 1.525 mm and print 0.475 mm to the rim,
    under min_path. Their neighbours, twice as far apart, would need 2 x 2 tan(pi / 40) = 0.314 mm at the
    rim: over a widest width of 0.28 the outer rays start early, 1 mm before the rim; under 0.35 they are
    left out (start at inf); the other rays keep their levels' starts."""
    counts, radii = fan_levels(80, LO)
    fan = Fan(centre=(0.0, 0.0), level_counts=counts, start_radii=radii)
    pieces = ray_pieces(D.disk(radius_mm=2.0), (0.0, 0.0), 2 * np.pi * np.arange(80) / 80, 3.0)
    outer = np.arange(80) % 2 == 1
    for widest, expected in ((0.28, 1.0), (0.35, np.inf)):
        starts = ray_starts(fan, pieces, min_path=1.0, widest=widest, shortest=0.2)
        # the disk's polygon puts the rim within 1e-4 of 2 mm
        assert starts[outer] == pytest.approx(np.full(40, expected), abs=2e-4)
        assert np.array_equal(starts[~outer], fan.level_starts()[~outer])


def _fan_slice(field, layers=1, **kw):
    tp = slice_field(field, SliceSettings(variable_width=True, layers=layers, **kw))
    return tp, slice_quality(tp, field)


@pytest.mark.slow
def test_the_fan_meets_the_variable_width_targets_on_the_radial_disk():
    """Issue 6's variable-width targets (coverage >= 99.5 %, overlap <= 2 %, error <= 1 deg; measured
    99.83 / 0.26 / 0.96 and 99.80 / 0.29 / 0.96 on the two layers, painted at the widths the G-code's
    segments print, the streamlines' 99.49 / 2.95 / 1.37), no path under 1 mm, and no
    pile-up at the defect: within 0.4 mm of it the bands printed (length x width) cover at most 1.3 x
    its area, a pile-up of every ray would be 60 x (measured 1.08: the core's 3 rays overlap within 35 um)."""
    field = D.radial(shape=D.disk(radius_mm=5.0))
    tp, q = _fan_slice(field, layers=2)
    for layer in (0, 1):
        q = slice_quality(tp, field, layer=layer)
        assert q["coverage"] >= 0.995 and q["overlap"] <= 0.02 and q["angle_error_deg"] <= 1.0, q
        assert q["min_path_mm"] >= 1.0
        painted = 0.0
        for p in np.flatnonzero(tp.layer == layer):
            seg, start = tp.path(p), tp.starts[p]
            width = 0.5 * (tp.width_mm[start:tp.starts[p + 1] - 1] + tp.width_mm[start + 1:tp.starts[p + 1]])
            mid = 0.5 * (seg[1:] + seg[:-1])
            inner = np.linalg.norm(mid, axis=1) < 0.4
            painted += (np.linalg.norm(np.diff(seg, axis=0), axis=1) * width)[inner].sum()
        assert painted <= 1.3 * math.pi * 0.4 ** 2


def test_the_streamlines_still_slice_a_radial_disk_at_variable_width_when_asked():
    """radial_fan = false: the streamlines, as before the fan (measured 99.49 / 2.95 / 1.37)."""
    field = D.radial(shape=D.disk(radius_mm=5.0))
    _, q = _fan_slice(field, radial_fan=False)
    assert q["coverage"] >= 0.99 and q["overlap"] <= 0.04 and q["angle_error_deg"] <= 2.0


def test_fan_rays_follow_the_director_exactly():
    """Every ray's vertices lie on the line from the centre at its angle (to round-off), and what the
    slice prints follows the director but for the links between rays (under 2 % of the length)."""
    from icfprint.slicer.fan import fan_lines

    centre = np.array([0.4, -0.2])
    field = D.radial(shape=D.disk(radius_mm=3.0), centre_mm=tuple(centre))
    fan = plan_fan(field.shape, centre, narrowest=LO, widest=HI, min_path=1.0, shortest=0.2)
    lines, widths = fan_lines(fan, field.shape, phase=0.25, narrowest=LO, widest=HI, step=0.05, min_path=1.0,
                              shortest=0.2, max_width_change=0.002)
    rays_seen = set()
    for line in lines:
        away = line - centre
        angle = np.arctan2(away[-1, 1], away[-1, 0])
        j = int(round(np.mod(angle / (2 * np.pi) * fan.rays - 0.25, fan.rays))) % fan.rays
        rays_seen.add(j)
        expected = 2 * np.pi * (j + 0.25) / fan.rays
        off = away[:, 0] * np.sin(expected) - away[:, 1] * np.cos(expected)
        assert np.abs(off).max() < 1e-12
    # every ray that starts nearer the centre than the nearest edge (2.55 mm) is printed
    assert rays_seen >= {j for j in range(fan.rays) if fan.start_radii[fan.level_of(j)] < 2.5}
    for line, width in zip(lines, widths):
        r = np.hypot(*(line - centre).T)
        # a new ray starts at the narrowest width (its neighbours, started, are one gap away)
        if r[0] > 1e-9:
            assert width[0] == pytest.approx(LO, abs=1e-12)
        # the taper is drawn in steps of at most 2 um; larger ones are the ~10 um width steps where
        # neighbours start
        jumps = np.abs(np.diff(width)) > 0.002 * (1 + 1e-9)
        assert np.all(np.diff(r)[jumps] <= 3 * WIDTH_STEP_MM + 1e-12)
    tp, _ = _fan_slice(field)
    exact = tp.director_error_rad < 1e-9
    lengths = tp.segment_lengths()
    assert lengths[exact].sum() >= 0.98 * lengths.sum()


def _assert_on_the_shape_but_ends(tp, shape):
    """Every vertex on the shape (1 um) but path ends, which an oblique edge moves past it by at most
    ``ends.farthest_overshoot_mm`` (the default ``end_overshoot``)."""
    from icfprint.slicer.ends import farthest_overshoot_mm

    outside = shapely.distance(shape, shapely.points(tp.points))
    is_end = np.zeros(len(outside), dtype=bool)
    is_end[tp.starts[:-1]] = is_end[tp.starts[1:] - 1] = True
    assert outside[~is_end].max() < 1e-6
    assert outside.max() <= farthest_overshoot_mm(SliceSettings().end_overshoot, tp.width_mm.max()) + 1e-9


@pytest.mark.parametrize("shape, centre", [(D.disk(radius_mm=8.0), (1.0, 2.0)), (D.disk(radius_mm=8.0), (0.0, 0.0)),
                                           (D.rect(size_mm=(12.0, 8.0)), (3.3, 4.1))])
def test_the_fans_core_rays_are_not_joined_through_the_centre(shape, centre):
    """The core's rays (up to FAN_MAX_CORE_RAYS) all start at the centre. A fuzz helper found them joined
    there in pairs by zero-length links, into paths that turned at the centre and crossed each other
    there (three paths through it on the 8 mm disk about (1, 2)): where more than two ends meet, no link
    joins them. Checked with shapely: no two paths cross, and no path runs through the centre."""
    field = D.radial(shape=shape, centre_mm=centre)
    for layers in (1, 2):
        tp = slice_field(field, SliceSettings(variable_width=True, layers=layers))
        assert tp.layer_methods[0] == "radial fan"
        assert _crossing_path_pairs(tp) == ([], [])
        for p in range(tp.n_paths):
            inner = tp.path(p)[1:-1]
            assert len(inner) == 0 or np.hypot(*(inner - np.array(centre)).T).min() > 1e-6


@pytest.mark.parametrize("name, shape, centre", [
    ("annulus", D.disk(radius_mm=5.0).difference(D.disk(radius_mm=1.5)), (0.0, 0.0)),
    ("disk with a hole", D.disk(radius_mm=5.0).difference(D.disk(radius_mm=1.0, centre_mm=(2.5, 0.0))), (0.0, 0.0)),
    ("L shape", shapely.box(0, 0, 6, 6).difference(shapely.box(3, 3, 6, 6)), (2.0, 2.0)),
    ("square off centre", shapely.box(-3, -4, 7, 6), (0.0, 0.0)),
])
def test_fan_paths_on_holes_and_concave_corners(name, shape, centre):
    """Inside the shape, widths in range, no path crossing another or itself, short paths only where the
    shape cuts them, and better than the streamlines on overlap and error (measured, painted at the
    widths the segments print: annulus 99.83 / 0.19 / 0.74 against 99.62 / 2.21 / 1.08; disk with a hole
    99.68 / 0.42 / 0.95 against 99.41 / 2.78 / 1.38; L 98.02 / 1.65 / 1.57 against 98.27 / 4.05 / 2.18;
    square 99.33 / 0.36 / 0.82 against 99.18 / 2.80 / 1.28). Coverage may be lower by the wedges the rays'
    flat ends leave where they cross edges obliquely (``fan.wedge_share``): the L's is 0.25 % under the
    streamlines', its estimate 1.1 %."""
    field = D.radial(shape=shape, centre_mm=centre)
    assert fan_centre(field, _grid(field), SliceSettings(variable_width=True)) == pytest.approx(centre, abs=1e-9)
    tp, q = _fan_slice(field)
    _, q_lines = _fan_slice(field, radial_fan=False)
    assert q["overlap"] < q_lines["overlap"] and q["angle_error_deg"] < q_lines["angle_error_deg"]
    # the coverage the rays' flat ends may lose at oblique edges: the wedge estimate (tested against a
    # square's closed form), at least 0.5 %
    from icfprint.slicer.fan import wedge_share

    assert q["coverage"] > q_lines["coverage"] - max(0.005, wedge_share(shape, centre, 0.2, sample_mm=0.2))
    assert tp.width_mm.min() >= LO - 1e-12 and tp.width_mm.max() <= HI + 1e-12
    _assert_on_the_shape_but_ends(tp, shape)
    lines = [LineString(tp.path(p)) for p in range(tp.n_paths)]
    assert all(l.is_simple for l in lines)
    tree = shapely.STRtree(lines)
    for i, j in tree.query(lines, predicate="intersects").T:
        if i < j:
            # rays that meet at the defect touch there, and nowhere else
            where = lines[i].intersection(lines[j])
            assert where.geom_type == "Point" and where.distance(shapely.Point(centre)) < 1e-9, (i, j, where)
    assert _short_paths_touch_boundary(tp, field, 1.0, tol=SHORT_PATH_END_TOL)


@pytest.mark.parametrize("field, why", [
    (D.radial(shape=shapely.box(50.0, 0.0, 56.0, 4.0)), "centre outside the shape's hull"),
    (D.radial(shape=shapely.Polygon([(0, 0), *[(5 * math.cos(a), 5 * math.sin(a))
                                               for a in np.radians(np.linspace(-22.5, 22.5, 50))]])),
     "centre at the apex of a 45 deg pie, which the fan's rays leave slivers beside"),
    (D.radial(shape=D.disk(radius_mm=5.0), centre_mm=(4.8, 0.0)), "centre within min_path of the edge"),
    (D.radial(shape=D.disk(radius_mm=0.3)), "centre within min_path of the edge"),
])
def test_the_streamlines_slice_where_a_fan_would_print_worse(field, why):
    """Outside the hull the rays graze the sector's edges (fan 98.1 % coverage on the far box against the
    streamlines' 99.8 %); a defect near the edge would start rays that end within min_path; in a wedge
    narrower than FAN_MIN_EDGE_ANGLE_DEG about a centre on its edge the rays leave slivers along both
    edges (the 45 deg pie's fan 97.79 / 5.26 / 1.07 against 99.22 / 2.49 / 1.74)."""
    settings = SliceSettings(variable_width=True)
    assert fan_centre(field, _grid(field), settings) is None, why
    a = slice_field(field, settings)
    b = slice_field(field, SliceSettings(variable_width=True, radial_fan=False))
    assert np.array_equal(a.points, b.points) and np.array_equal(a.width_mm, b.width_mm)


L_SHAPE = shapely.box(0, 0, 6, 6).difference(shapely.box(3, 3, 6, 6))


@pytest.mark.parametrize("field", [
    D.radial(shape=D.rect(size_mm=(10.0, 10.0))),  # a square's corner
    D.radial(shape=L_SHAPE, centre_mm=(3.0, 3.0)),  # an L's inner corner (its fit lands 4e-16 mm off it)
    D.radial(shape=D.disk(radius_mm=5.0).intersection(shapely.box(-6, 0, 6, 6))),  # a half disk's flat edge
    D.radial(shape=D.disk(radius_mm=5.0, centre_mm=(5.0, 0.0))),  # on a disk's rim (its fit lands outside)
], ids=["square corner", "L inner corner", "half disk", "disk rim"])
def test_a_centre_on_the_edge_prints_as_a_fan_better_than_the_streamlines(field):
    """No ray starts towards a near edge from a centre on it. Measured, fan against streamlines: the
    square 99.49 / 1.27 / 0.44 against 99.40 / 1.90 / 0.81, the L 99.00 / 1.78 / 1.45 against 98.58 / 3.59 /
    1.92, the half disk 99.69 / 1.63 / 0.99 against 99.29 / 2.96 / 1.60, the disk 99.20 / 0.62 / 0.63
    against 99.29 / 2.31 / 1.08. The bounds are under those gaps (overlap 0.63-1.81 %, error 0.37-0.61
    deg); coverage may be 0.2 % lower (the disk's rim: 0.09 %)."""
    settings = SliceSettings(variable_width=True)
    assert fan_centre(field, _grid(field), settings) is not None
    q_fan = slice_quality(slice_field(field, settings), field)
    q_lines = slice_quality(slice_field(field, SliceSettings(variable_width=True, radial_fan=False)), field)
    assert q_fan["method"] == "radial fan" and q_lines["method"] == "streamlines"
    assert q_fan["overlap"] <= q_lines["overlap"] - 0.0039
    assert q_fan["angle_error_deg"] <= q_lines["angle_error_deg"] - 0.18
    assert q_fan["coverage"] >= q_lines["coverage"] - 0.002


def test_no_ray_runs_along_an_edge_through_the_centre():
    """About a square's corner, layer 0's fan is turned to put both sides half way between rays, and the
    offset layer's rays that would lie on them are left out: a ray along a side printed half its band
    outside (spill 2.7 % of the painted area, now 1.50 % and 1.25 %, the rest at the far sides' flat
    ends; 1.73 % and 1.48 % with those ends moved past the edge, ``end_overshoot``). The ray beside the
    open side, whose taper diverges, took a vertex every 2 um (10 503 over 46 mm on a 20 mm square): no ray has 50 vertices per mm (its step is 0.2 mm; a taper that follows
    its neighbours to 2 um in width takes up to 20 per mm near the corner)."""
    field = D.radial(shape=D.rect(size_mm=(10.0, 10.0)))
    tp = slice_field(field, SliceSettings(variable_width=True, layers=2))
    sides = shapely.MultiLineString([[(0, 0), (10, 0)], [(0, 0), (0, 10)]])
    for p in range(tp.n_paths):
        line = tp.path(p)
        middles = shapely.points(0.5 * (line[1:] + line[:-1]))
        assert shapely.distance(sides, middles).max() > 1e-6, p  # a ray, not a run along a side
        length = float(np.hypot(*np.diff(line, axis=0).T).sum())
        if length > 2.0:
            assert len(line) < 50.0 * length, (p, len(line), length)
    for layer in (0, 1):
        assert slice_quality(tp, field, layer=layer)["spill"] < 0.02, layer


@pytest.mark.parametrize("turn_deg", [0.0, 10.0, 30.0, 180.9375])
@pytest.mark.parametrize("rays", [6, 14, 16, 448])
def test_the_edge_turn_puts_both_edges_half_way_between_rays(turn_deg, rays):
    """A square about the middle of its left edge, turned about that point: the edges through the centre
    run at 90 + turn and 270 + turn deg, and every ray lies half a ray spacing from the nearer of them
    (review: the first piece of the circle inside the shape starts at angle 0 where that points inside,
    which was taken for an edge, and put rays on both edges)."""
    from shapely import affinity

    from icfprint.slicer.fan import edge_directions, edge_phase

    square = affinity.rotate(shapely.box(0.0, 0.0, 10.0, 10.0), turn_deg, origin=(0.0, 5.0))
    phase = edge_phase(edge_directions(square, (0.0, 5.0), 0.2), rays)
    angles = 360.0 * (np.arange(rays) + phase) / rays
    for edge in (90.0 + turn_deg, 270.0 + turn_deg):
        gap = np.abs(np.mod(angles - edge + 180.0, 360.0) - 180.0).min()
        assert gap == pytest.approx(180.0 / rays, abs=1e-9)


def test_rays_that_miss_the_shape_are_skipped():
    """An L whose radial centre lies in its notch (inside the hull, outside the shape): the rays towards
    the notch miss the shape, and their empty intersections broke the radii's arrays (fuzz helper)."""
    field = D.radial(shape=shapely.box(0, 0, 6, 6).difference(shapely.box(3, 3, 6, 6)), centre_mm=(4.0, 4.0))
    assert fan_centre(field, _grid(field), SliceSettings(variable_width=True)) is not None
    tp, q = _fan_slice(field, layers=2)
    assert tp.n_paths > 0 and q["coverage"] > 0.97


def test_a_shape_no_ray_fits_in_is_left_to_the_streamlines():
    """A ring narrower than a line width round the defect: no ray is longer than a line width, and the
    streamlines' clear error is the answer (the fan returned no path at all)."""
    from icfprint.slicer import ShapeTooSmall

    field = D.radial(shape=D.disk(radius_mm=0.4).difference(D.disk(radius_mm=0.25)))
    with pytest.raises(ShapeTooSmall, match="line_width_mm = 0.3"):
        slice_field(field, SliceSettings(variable_width=True, line_width_mm=0.3, spacing_mm=0.3))


def test_the_fan_is_laid_out_at_the_spacing():
    """At 0.3 mm spacing and 0.2 mm lines the fan tiles at 0.18-0.42 mm and prints each band as wide as
    the line allows (0.12-0.28 mm), as the streamlines' variable widths follow their spacing: the printed
    length drops to about 2 / 3 (measured 0.67), the bands under 0.28 mm still tile (no overlap), the
    wider ones leave holes; at 0.15 mm spacing the bands under 0.12 mm overlap."""
    field = D.radial(shape=D.disk(radius_mm=5.0))
    tight, q_tight = _fan_slice(field)
    loose, q_loose = _fan_slice(field, spacing_mm=0.3)
    assert loose.path_lengths().sum() / tight.path_lengths().sum() == pytest.approx(2 / 3, rel=0.05)
    assert loose.width_mm.min() >= LO - 1e-12 and loose.width_mm.max() <= HI + 1e-12
    assert 0.8 < q_loose["coverage"] < 0.99 and q_loose["overlap"] < 0.005
    dense, q_dense = _fan_slice(field, spacing_mm=0.15)
    assert q_dense["coverage"] > 0.999 and q_dense["overlap"] > 0.02


def test_the_report_says_how_each_layer_was_laid_out(tmp_path):
    """slice.method (and offset_layer.method) in the JSON report, and the CLI summary names the fan."""
    import json

    import tomli_w

    from icfprint.cli import main

    scene = tmp_path / "fan.toml"
    body = {"name": "fan", "material": {"preset": "thermal"},
            "pattern": {"kind": "radial", "layers": 2, "layer_height_mm": 0.1,
                        "shape": {"kind": "disk", "radius_mm": 2.5}},
            "slice": {"variable_width": True}, "printer": {"profile": "marlin"}, "outputs": {"want": ["gcode"]}}
    for fan, method in ((True, "radial fan"), (False, "streamlines")):
        body["slice"]["radial_fan"] = fan
        scene.write_text(tomli_w.dumps(body))
        assert main(["run", str(scene), "--out", str(tmp_path)]) == 0
        report = json.loads((tmp_path / "fan.json").read_text())["slice"]
        assert report["method"] == method and report["offset_layer"]["method"] == method


def test_radial_fan_is_a_scene_key_on_by_default():
    import tomllib

    from icfprint.scene import SceneError, dump_scene, scene_from_dict
    from icfprint.stages import slice_settings

    assert slice_settings(scene_from_dict({})).radial_fan is True
    off = scene_from_dict({"slice": {"radial_fan": False}})
    assert slice_settings(off).radial_fan is False
    assert scene_from_dict(tomllib.loads(dump_scene(off)), base_dir=off.base_dir) == off
    with pytest.raises(SceneError, match="slice.radial_fan"):
        scene_from_dict({"slice": {"radial_fan": "yes"}})
    with pytest.raises(ValueError, match="slice.radial_fan"):
        SliceSettings(radial_fan=1)


@pytest.mark.parametrize("settings", [SliceSettings(), SliceSettings(variable_width=True, width_range=(0.8, 1.2)),
                                      SliceSettings(variable_width=True, width_range=(1.0, 1.0))])
def test_the_fan_needs_variable_width_over_a_wide_range(settings):
    """A level's bands span 2 x in width: at constant width or a range under 1.8 x the streamlines print
    (the fan at 0.8-1.2 covered 95.1 % of the 5 mm disk, the streamlines 98.1 %); at 0.75-1.4 the fan
    does (99.65 / 0.17 / 1.19 against 99.55 / 3.50 / 1.70)."""
    field = D.radial(shape=D.disk(radius_mm=5.0))
    assert fan_centre(field, _grid(field), settings) is None
    assert fan_centre(field, _grid(field), SliceSettings(variable_width=True, width_range=(0.75, 1.4))) is not None


def test_wedge_share_of_a_square_about_its_centre_has_its_closed_form():
    """An edge at distance a from the centre, from -a to a along it: the integral of |cos b| is
    2 (sqrt 2 - 1) a, so a square of half-side a loses W (sqrt 2 - 1) / (4 a) of its area (0.41 % at
    W = 0.2 mm, a = 5 mm). Sampled every 0.05 mm the sum is within 1e-4 of it."""
    from icfprint.slicer.fan import wedge_share

    a, w = 5.0, 0.2
    got = wedge_share(shapely.box(-a, -a, a, a), (0.0, 0.0), w, sample_mm=0.05)
    assert got == pytest.approx(w * (math.sqrt(2.0) - 1.0) / (4.0 * a), rel=1e-4)


def test_a_strip_the_rays_graze_prints_streamlines():
    """A 23 x 0.7 mm strip about a centre on its axis (min_path 0, so the edge rule does not decide): the
    rays cross its long edges at grazing angles, 7 % of it estimated in wedges; the fan printed 94.1 %
    against the streamlines' 98.6 %."""
    field = D.radial(shape=shapely.box(-11.43, -0.3468, 11.43, 0.3468), centre_mm=(2.716, 0.0))
    assert fan_centre(field, _grid(field), SliceSettings(variable_width=True, min_path_mm=0.0)) is None


def test_alternate_layers_turn_the_fan_by_half_its_outer_spacing():
    field = D.radial(shape=D.disk(radius_mm=3.0))
    tp = slice_field(field, SliceSettings(variable_width=True, layers=2))
    grid = _grid(field)
    fan = plan_fan(field.shape, fan_centre(field, grid, SliceSettings(variable_width=True)), narrowest=LO, widest=HI,
                   min_path=1.0, shortest=0.2)

    def phases(layer):
        ends = [tp.path(p) for p in range(tp.n_paths) if tp.layer[p] == layer]
        angles = np.concatenate([np.arctan2(e[:, 1], e[:, 0])[np.hypot(e[:, 0], e[:, 1]) > 2.9] for e in ends])
        return np.mod(angles / (2.0 * np.pi / fan.rays), 1.0)

    assert np.allclose(np.minimum(phases(0), 1.0 - phases(0)), 0.0, atol=1e-6)
    assert np.allclose(phases(1), 0.5, atol=1e-6)


@hsettings(max_examples=12, deadline=None)
@given(radius=st.floats(2.0, 6.0), cx=st.floats(-0.5, 0.5), cy=st.floats(-0.5, 0.5),
       hole=st.floats(0.0, 0.8), line=st.sampled_from([0.2, 0.3]))
# found by the explore profile (480 random cases): the fan's overlap 0.78 / 1.11 / 0.65 % over the
# streamlines', each with more coverage and less error than theirs
@example(radius=2.0, cx=-0.49609375, cy=0.0, hole=0.5, line=0.3)
@example(radius=2.0, cx=0.125, cy=0.5, hole=0.25, line=0.2)
@example(radius=2.0, cx=0.115, cy=0.5, hole=0.0, line=0.2)
def test_fan_invariants_over_disks_with_holes(radius, cx, cy, hole, line):
    """Random disks (the defect off their centre, an optional hole beside it, two line widths): widths in
    the range, vertices in the shape, short paths only where the shape cuts them, and no worse than the
    streamlines on coverage (0.5 % of slack) and overlap (1.5 %: on small disks both overlaps move by
    about 1 % for micrometre moves of the defect, the streamlines' 4.6-5.8 % over 20 um of cx, and the
    fan's exceeded them by up to 1.1 % where it also printed 0.5-1.8 % more), nor on error unless at its own floor (0.1 deg
    of slack: on a 2.27 mm disk the streamlines score 2.20 deg by leaving 0.7 % of the disk unprinted,
    the fan 2.25 on its floor of 2.26 with all of it printed; measured on 2 mm disks with
    the defect 0.5 mm off centre: fan 98.97 / 3.97 / 2.28, streamlines 98.96 / 4.97 / 2.64: rays of a
    level that would start too near the near rim start early or not at all, beside neighbours that
    then print off-centre in their gaps)."""
    shape = D.disk(radius_mm=radius)
    if hole > 0.0:
        # a hole's edge nearer the defect than min_path makes the slicer print streamlines instead
        hx = cx + 1.1 + hole
        assume(hx + hole < radius - 0.2)
        shape = shape.difference(D.disk(radius_mm=hole, centre_mm=(hx, cy)))
    field = D.radial(shape=shape, centre_mm=(cx, cy))
    settings = SliceSettings(variable_width=True, line_width_mm=line, spacing_mm=line)
    assert fan_centre(field, _grid(field), settings) is not None
    tp = slice_field(field, settings)
    q = slice_quality(tp, field)
    lines = slice_field(field, SliceSettings(variable_width=True, line_width_mm=line, spacing_mm=line,
                                             radial_fan=False))
    q_lines = slice_quality(lines, field)
    assert tp.width_mm.min() >= 0.6 * line - 1e-12 and tp.width_mm.max() <= 1.4 * line + 1e-12
    _assert_on_the_shape_but_ends(tp, shape)
    assert q["coverage"] >= q_lines["coverage"] - 0.005, (q, q_lines)
    assert q["overlap"] <= q_lines["overlap"] + 0.015, (q, q_lines)
    assert q["angle_error_deg"] <= max(q_lines["angle_error_deg"], q["angle_error_floor_deg"]) + 0.1, (q, q_lines)
    assert _short_paths_touch_boundary(tp, field, 1.0, tol=SHORT_PATH_END_TOL, line_width=line)


def _segment_bands(tp):
    """Independent of the rasteriser: each printed segment as a rectangle of its mean width (shapely)."""
    polys = []
    for p in range(tp.n_paths):
        pts, width = tp.path(p)[:, :2], tp.width_mm[tp.starts[p]:tp.starts[p + 1]]
        for k in range(len(pts) - 1):
            d = pts[k + 1] - pts[k]
            length = float(np.hypot(*d))
            if length > 0.0:
                n = np.array([-d[1], d[0]]) / length * 0.25 * (width[k] + width[k + 1])
                polys.append(shapely.Polygon([pts[k] + n, pts[k + 1] + n, pts[k + 1] - n, pts[k] - n]))
    return polys


@pytest.mark.parametrize("shape, centre, min_share, max_overlap", [
    (D.rect(size_mm=(10, 6)), (3, 2), 0.9952, 0.0053),
    (D.disk(radius_mm=3), (1.5, 0.4), 0.9935, 0.0145),
    (D.rect(size_mm=(10, 10), corner_mm=(-5, -5)), (0.3, -0.2), 0.9966, 0.0037)], ids=["rect", "disk", "square"])
def test_a_ray_beside_a_missing_neighbour_prints_in_the_middle_of_its_band(shape, centre, min_share, max_overlap):
    """Near the edge a ray of a level may start early or be left out (``ray_starts``); a ray beside it then
    has a nearer neighbour on one side than on the other, and printed on itself its band overlapped the
    near one's and left a slit beside the far one (a radial field about (3, 2) in a 10 x 6 mm rectangle:
    four stripe pairs). Shifted into the middle of its band (``band_centre_shifts``), measured with
    shapely rectangles per segment: coverage / overlap 99.47 / 0.58 -> 99.57 / 0.47 % (rect), 99.19 /
    1.63 -> 99.38 / 1.43 % (off-centre disk), 99.62 / 0.41 -> 99.70 / 0.32 % (square). The segments
    leave the director (radial) by 0.02-0.06 deg on average, at most the ramp's 5 deg and the turn the
    shift already has about the centre (measured 5.19-5.40 deg: 6 allowed); a centred disk is
    unchanged (no neighbour is missing)."""
    field = D.radial(shape=shape, centre_mm=centre)
    tp = slice_field(field, SliceSettings(variable_width=True))
    bands = _segment_bands(tp)
    union = shapely.union_all(bands)
    share = shapely.intersection(union, shape).area / shape.area
    overlap = sum(b.area for b in bands) / union.area - 1.0
    assert share >= min_share and overlap <= max_overlap, (share, overlap)
    turned = length = 0.0
    for p in range(tp.n_paths):
        pts = tp.path(p)[:, :2]
        seg, mid = np.diff(pts, axis=0), 0.5 * (pts[1:] + pts[:-1]) - np.asarray(centre)
        seg_length = np.hypot(*seg.T)
        sine = np.abs(seg[:, 0] * mid[:, 1] - seg[:, 1] * mid[:, 0]) / (seg_length * np.hypot(*mid.T) + 1e-300)
        angle = np.degrees(np.arcsin(np.minimum(sine, 1.0)))
        assert np.all(angle[seg_length > 1e-6] <= 6.0), p
        turned, length = turned + float(angle @ seg_length), length + float(seg_length.sum())
    assert turned / length <= 0.08


def test_band_centre_shifts_fill_the_band_keep_to_the_near_side_and_ramp():
    """The shift puts the printed band in the middle of the ray's own band; where the line is narrower
    than the band, against its nearer side; changes ramp at no more than BAND_SHIFT_SLOPE."""
    from icfprint.slicer.fan import BAND_SHIFT_SLOPE, band_centre_shifts

    r = np.linspace(1.0, 3.0, 201)
    minus, plus = np.full_like(r, 0.05), np.full_like(r, 0.10)
    assert np.allclose(band_centre_shifts(r, minus, plus, np.full_like(r, 0.15)), 0.025)  # fills [-0.05, 0.1]
    assert np.allclose(band_centre_shifts(r, minus, plus, np.full_like(r, 0.12)), 0.01)  # touches -0.05
    assert np.allclose(band_centre_shifts(r, minus, minus, np.full_like(r, 0.12)), 0.0)
    step = np.where(r < 2.0, 0.05, 0.11)  # a neighbour on the plus side left out beyond r = 2
    shift = band_centre_shifts(r, minus, step, np.full_like(r, 0.16))
    assert shift[0] == pytest.approx(0.0) and shift[-1] == pytest.approx(0.03)
    assert np.all(np.abs(np.diff(shift)) <= BAND_SHIFT_SLOPE * np.diff(r) + 1e-12)
    assert shift[np.searchsorted(r, 2.0)] == pytest.approx(0.015, abs=0.002)  # the ramp is centred on the step


@pytest.mark.parametrize("shape, centre", [
    (D.rect(size_mm=(10, 6)), (0.0, 0.0)), (D.rect(size_mm=(10, 6)), (5.0, 0.0)),
    (shapely.box(0, 0, 8, 8).difference(shapely.box(2, 2, 6, 8)), (4.0, 4.0))], ids=["corner", "mid-edge", "U"])
def test_shifted_rays_start_unshifted_and_do_not_cross(shape, centre):
    """Second review of the band centring: a ray from a centre on the edge was shifted at the centre and
    its start moved back past it onto the edge, and rays crossed there (1-3 pairs, both layers); a ray
    entering across an edge (a U-shape about a centre in its notch) took a half-width shift from the
    edge's rounding at its entry vertex, ramped 0.5 mm into the ray (99.52 -> 99.40 %). Each ray's shift
    now starts from 0 at its start, and none is taken at a vertex on the edge. No crossings (segment test,
    both layers); the U prints as before the centring (shapely share 99.51 %, overlap 1.27 %)."""
    from icfprint.slicer.fill import crossing_pairs

    field = D.radial(shape=shape, centre_mm=centre)
    tp = slice_field(field, SliceSettings(variable_width=True, layers=2))
    for layer in (0, 1):
        assert not crossing_pairs([tp.path(p)[:, :2] for p in np.flatnonzero(tp.layer == layer)]), layer
    if centre == (4.0, 4.0):
        bands = _segment_bands(slice_field(field, SliceSettings(variable_width=True)))
        union = shapely.union_all(bands)
        assert shapely.intersection(union, shape).area / shape.area >= 0.9950
        assert sum(b.area for b in bands) / union.area - 1.0 <= 0.0130
