"""The quality rasteriser against independent computations: analytic band areas and shapely buffers."""
from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString

from icfprint import director as D
from icfprint.slicer.quality import PIXELS_PER_LINE, director_error_floor, paint, raster_metrics, rasterise_polygon

W = 0.2
PIXEL = W / PIXELS_PER_LINE


def _ragged(lines, widths=None):
    pts = np.vstack(lines)
    starts = np.concatenate([[0], np.cumsum([len(l) for l in lines])])
    w = np.full(len(pts), W) if widths is None else np.concatenate(widths)
    return pts, w, starts


def _metrics(field, lines, widths=None):
    pts, w, starts = _ragged(lines, widths)
    return raster_metrics(paint(pts, w, starts, field.shape, field.angle, pixel_mm=PIXEL))


def _line(a, b, n=50):
    t = np.linspace(0.0, 1.0, n)[:, None]
    return np.asarray(a, float) + t * (np.asarray(b, float) - np.asarray(a, float))


def test_one_line_in_rectangle_covers_band_area_over_rectangle_area():
    field = D.uniform(shape=D.rect(size_mm=(10.0, 2.0)), angle_rad=0.0)
    m = _metrics(field, [_line((1.0, 1.0 + 0.3 * PIXEL), (9.0, 1.0 + 0.3 * PIXEL))])
    # band 8 x 0.2 mm over 20 mm^2; a pixel row is 1/9 of the band, so the pixel count is exact up to
    # the two flat ends (one pixel column each: 2 x 9 pixels of 3240 painted, ~0.6 %)
    assert m["coverage"] == pytest.approx(8.0 * W / 20.0, rel=0.01)
    assert m["overlap"] == 0.0
    assert m["spill"] == 0.0
    assert m["angle_error_deg"] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("gap", [0.1, 0.15, 0.2])
def test_two_parallel_lines_overlap_matches_analytic_value(gap):
    field = D.uniform(shape=D.rect(size_mm=(10.0, 2.0)), angle_rad=0.0)
    y0 = 1.0 + 0.3 * PIXEL  # generic position: no band edge on a row of pixel centres
    m = _metrics(field, [_line((1.0, y0), (9.0, y0)), _line((1.0, y0 + gap), (9.0, y0 + gap))])
    # painted area L (w + gap), painted twice L (w - gap): overlap = (w - gap)/(w + gap). Pixel rows
    # quantise every band edge: the overlapped and the painted row counts are each uncertain by one row.
    expected = max(W - gap, 0.0) / (W + min(gap, W))
    rows = (W + gap) / PIXEL
    assert m["overlap"] == pytest.approx(expected, abs=1.5 / rows)


def test_joints_of_one_smooth_path_count_once_and_a_hairpin_counts_twice():
    field = D.uniform(shape=D.rect(size_mm=(10.0, 2.0)), angle_rad=0.0)
    # many tiny collinear segments: every pixel is covered by ~ 20 consecutive segments, still one pass
    y0 = 1.0 + 0.3 * PIXEL
    fine = _line((1.0, y0), (9.0, y0), n=400)
    assert _metrics(field, [fine])["overlap"] == 0.0
    # the same path going out and coming back 0.1 mm higher: the return is a second pass
    back = _line((9.0, y0 + 0.1), (1.0, y0 + 0.1), n=400)
    hairpin = np.vstack([fine, back])
    two = _metrics(field, [fine, back])["overlap"]
    one = _metrics(field, [hairpin])["overlap"]
    assert one == pytest.approx(two, abs=0.01)  # the U-turn itself adds a little painted area only
    assert one > 0.25


def test_director_error_of_a_tilted_line_is_its_tilt():
    field = D.uniform(shape=D.rect(size_mm=(10.0, 4.0)), angle_rad=0.0)
    tilt = np.radians(10.0)
    a = np.array([1.0, 1.0])
    b = a + 7.0 * np.array([np.cos(tilt), np.sin(tilt)])
    m = _metrics(field, [_line(a, b)])
    assert m["angle_error_deg"] == pytest.approx(10.0, abs=1e-6)  # exact: every pixel sees the same angle
    # headless: the reversed line has the same error
    assert _metrics(field, [_line(b, a)])["angle_error_deg"] == pytest.approx(10.0, abs=1e-6)


def test_variable_width_band_area_is_the_mean_width_times_the_length():
    field = D.uniform(shape=D.rect(size_mm=(10.0, 2.0)), angle_rad=0.0)
    line = _line((1.0, 1.0 + 0.3 * PIXEL), (9.0, 1.0 + 0.3 * PIXEL), n=81)
    widths = np.linspace(0.12, 0.28, 81)
    m = _metrics(field, [line], [widths])
    # area 8 x (0.12 + 0.28)/2 = 1.6 mm^2 of 20; pixel quantisation of two sloped edges: ~1 % relative
    assert m["coverage"] == pytest.approx(1.6 / 20.0, rel=0.015)


def test_a_segment_paints_the_one_width_its_g_code_move_prints():
    # one segment from 0.12 to 0.28 mm wide, of which only x in [1, 3] lies in the shape: a G-code move
    # meters one E, so it prints the mean width, 0.2 mm, along its whole length (in the shape 2 x 0.2 =
    # 0.4 mm^2 of 6, by shapely's buffer of the centre line); a taper would paint 2 x 0.14 = 0.28 there
    field = D.uniform(shape=D.rect(size_mm=(3.0, 2.0)), angle_rad=0.0)
    centre = LineString([(1.0, 1.0 + 0.3 * PIXEL), (9.0, 1.0 + 0.3 * PIXEL)])
    printed = centre.buffer(0.5 * 0.2, cap_style="flat").intersection(field.shape).area / field.shape.area
    m = _metrics(field, [np.array(centre.coords)], [np.array([0.12, 0.28])])
    # the band is exactly 9 pixel rows (its centre 0.3 pixel off a row); what pixel quantisation is left is
    # at the flat start and the shape's edge, one column each of 90: 1.5 % relative bounds it
    assert m["coverage"] == pytest.approx(printed, rel=0.015)


def test_painting_outside_counts_as_spill_and_a_second_coat_outside_as_overlap():
    field = D.uniform(shape=D.rect(size_mm=(10.0, 2.0)), angle_rad=0.0)
    # a line along the bottom edge: half its band is outside the shape
    m = _metrics(field, [_line((1.0, 0.0), (9.0, 0.0))])
    assert m["spill"] == pytest.approx(0.5, abs=0.06)  # half the 9 pixel rows (4 or 5) lie outside
    m2 = _metrics(field, [_line((1.0, 0.0), (9.0, 0.0)), _line((1.0, 0.0), (9.0, 0.0))])
    assert m2["overlap"] == pytest.approx(1.0, abs=1e-9)


def test_scanline_mask_matches_shapely_containment_with_a_hole():
    shape = D.polygon(points_mm=[(0, 0), (6, 0), (6, 2), (3, 2), (3, 5), (0, 5)],
                      holes_mm=[[(1, 1), (2, 1), (2, 3), (1, 3)]])
    origin, pixel, size = (-0.3 + 0.0123, -0.3 + 0.0071), 0.05, (140, 120)
    mask = rasterise_polygon(shape, origin, pixel, size)
    gx, gy = np.meshgrid(origin[0] + pixel * np.arange(size[0]), origin[1] + pixel * np.arange(size[1]),
                         indexing="ij")
    expected = shapely.contains_xy(shape, gx, gy)
    assert np.array_equal(mask, expected)


def test_coverage_and_overlap_agree_with_shapely_buffer_areas():
    """Independent computation: union/sum of shapely buffers (flat caps, round joins) clipped to the shape."""
    from icfprint.slicer import SliceSettings, slice_field

    field = D.arc_strip(length_mm=6.0, width_mm=2.0)
    tp = slice_field(field, SliceSettings(layers=1))
    lines = [tp.path(p) for p in range(tp.n_paths)]
    m = _metrics(field, lines)
    bands = [LineString(l).buffer(0.5 * W, cap_style="flat", join_style="round") for l in lines]
    union = shapely.union_all(bands)
    coverage = union.intersection(field.shape).area / field.shape.area
    # paths of this slicer never come back over themselves, so sum(area) - union(area) = doubly painted area
    overlap = (sum(b.area for b in bands) - union.area) / union.area
    # pixel quantisation of band edges (1/9 of a width) on both sides of every path: ~1 % absolute
    assert m["coverage"] == pytest.approx(coverage, abs=0.01)
    assert m["overlap"] == pytest.approx(overlap, abs=0.01)
    assert m["spill"] == pytest.approx(union.difference(field.shape).area / union.area, abs=0.01)


def test_round_ends_agree_with_shapely_round_caps():
    """round_ends (Vector Slicer's fill matrix) against shapely buffers with round caps, on paths whose
    ends are many: an arc strip sliced as separate lines, so caps are a sizable share of the paint."""
    from icfprint.slicer import SliceSettings, slice_field
    from icfprint.slicer.quality import paint, raster_metrics

    field = D.arc_strip(length_mm=6.0, width_mm=2.0)
    tp = slice_field(field, SliceSettings(layers=1))
    lines = [tp.path(p) for p in range(tp.n_paths)]
    points = np.vstack(lines)
    starts = np.concatenate([[0], np.cumsum([len(l) for l in lines])])
    got = {ends: raster_metrics(paint(points, np.full(len(points), W), starts, field.shape, field.angle,
                                      pixel_mm=W / 9, round_ends=ends)) for ends in (False, True)}
    bands = [LineString(l).buffer(0.5 * W, cap_style="round", join_style="round") for l in lines]
    union = shapely.union_all(bands)
    coverage = union.intersection(field.shape).area / field.shape.area
    overlap = (sum(b.area for b in bands) - union.area) / union.area
    # the same ~1 % pixel quantisation as the flat-cap test above; the caps move these figures by
    # 1.7 % and 1.8 % here, so a raster that kept flat ends would fail both bounds
    assert got[True]["coverage"] == pytest.approx(coverage, abs=0.01)
    assert got[True]["overlap"] == pytest.approx(overlap, abs=0.01)
    assert got[True]["coverage"] > got[False]["coverage"]
    assert got[True]["overlap"] > got[False]["overlap"] + 0.01


# --- the director-error floor (quality.director_error_floor) ---------------------------------------

def _radial_floor_closed_form(radius, width):
    """Mean over a disk of min(w / (4 r), pi/4): |dpsi/dn| = 1/r for psi = theta, capped inside r_c = w/pi."""
    r_c = width / np.pi
    return (0.25 * np.pi * r_c ** 2 + 0.5 * width * (radius - r_c)) / radius ** 2


@pytest.mark.parametrize("radius", [2.0, 5.0, 20.0])
def test_error_floor_radial_disk_matches_closed_form(radius):
    field = D.radial(shape=D.disk(radius_mm=radius))
    got = director_error_floor(field.shape, field.angle, line_width_mm=W)
    # 0.5 %: cell-centre sampling of a smooth 1/r (the 256-gon's missing area is 1e-4)
    assert got == pytest.approx(np.degrees(_radial_floor_closed_form(radius, W)), rel=5e-3)


def test_error_floor_on_an_annulus_matches_closed_form():
    # a shape with a hole: mean of (w/4)/r over r0 < r < R is (w/2) / (R + r0), no cap
    r0, R = 1.0, 3.0
    field = D.radial(shape=D.disk(radius_mm=R).difference(D.disk(radius_mm=r0)))
    got = director_error_floor(field.shape, field.angle, line_width_mm=W)
    assert got == pytest.approx(np.degrees(0.5 * W / (R + r0)), rel=5e-3)  # as for the disk


def test_error_floor_arc_strip_matches_quadrature():
    from scipy.integrate import quad

    w = 2.0
    field = D.arc_strip(length_mm=10.0, width_mm=w)

    def per_y(y):  # (W / 4) |dpsi/dn| = W / (8 w sin psi) for S22, capped at pi/4
        psi = D.arc_strip_angle(y, w)
        return min(W / (8.0 * w * np.sin(psi)), 0.25 * np.pi) if psi > 0 else 0.25 * np.pi

    exact = np.degrees(quad(per_y, 0.0, w, points=[w * (1 - 1e-4)], limit=400)[0] / w)
    assert exact == pytest.approx(np.degrees(W / (4 * w)), rel=0.01)  # the cap removes < 1 %
    h = W / 3
    got = director_error_floor(field.shape, field.angle, line_width_mm=W)
    # Tolerance: near y = w the integrand is ~ (W / 8w) sqrt(w / (w - y)); one sample per cell gives
    # the integrable singularity's last cell (integral 2 sqrt(h) in s = w - y) h / sqrt(s_c), with the
    # last sample s_c = 0.38 h from the edge here (in [h/4, h]): within sqrt(h) of 2 sqrt(h), i.e. within
    # (W / 8w) sqrt(w h) / w in the mean;
    # plus 0.5 % for the smooth part.
    bound = np.degrees(W / (8 * w) * np.sqrt(w * h) / w)
    assert got == pytest.approx(exact, abs=bound + 0.005 * exact)


def test_error_floor_zero_for_fields_that_do_not_turn_across_themselves():
    azimuthal = D.azimuthal(shape=D.disk(radius_mm=3.0))  # psi depends on theta only; n_perp is radial
    uniform = D.uniform(shape=D.rect(size_mm=(4.0, 2.0)), angle_rad=0.3)
    for field in (azimuthal, uniform):
        assert director_error_floor(field.shape, field.angle, line_width_mm=W) == pytest.approx(0.0, abs=1e-6)


def test_lines_that_follow_the_director_exactly_score_the_floor_rate():
    """The floor's premise, checked with the rasteriser: radial spokes (exact streamlines of psi = theta)
    painted on an annulus score (w/4) x mean of 1/r along their length, i.e. (w/4) ln(R/r0) / (R - r0)."""
    r0, R = 2.0, 5.0
    field = D.radial(shape=D.disk(radius_mm=R).difference(D.disk(radius_mm=r0)))
    spokes = [np.outer(np.linspace(r0, R, 60), [np.cos(a), np.sin(a)])
              for a in np.linspace(0.0, 2 * np.pi, 24, endpoint=False)]  # 0.52 mm apart at r0: no overlap
    m = _metrics(field, spokes)
    assert m["overlap"] == 0.0
    expected = np.degrees(0.25 * W * np.log(R / r0) / (R - r0))
    # 1 %: the band's cross-section is sampled by about 9 pixel centres, whose mean |delta| differs from
    # w/4 by O((pixel / w)^2) ~ 1 % (measured 0.3 %)
    assert m["angle_error_deg"] == pytest.approx(expected, rel=0.01)


# 0.2082 mm: a raster origin taken from the margin (max width + 2 pixels) instead of the bounds would
# put the golden-fraction centres back on the 2.25-pixel lattice of band edges
@pytest.mark.parametrize("wide", [0.2, (9.0 + (5 ** 0.5 - 1) / 2 - 0.25) * PIXEL])
def test_band_edges_on_simple_fractions_are_not_a_rounding_question(wide):
    """Lines at simple fractions of the spacing from the shape's bounds (the seed lattice) put band
    edges at multiples of 0.05 mm = 2.25 pixels; with pixel centres half a pixel off the bounds those
    edges fell exactly on rows of centres, and a 1e-9 mm shift moved the overlap. Centres now sit a
    golden fraction off the bounds, also when a wider path makes the margin a non-integer number of
    pixels (``wide``). Reference: the same paths shifted by +-1e-9 mm must score the same."""
    field = D.uniform(shape=D.rect(size_mm=(3.0, 1.0)), angle_rad=0.0)
    lines = [_line((0.2, y), (2.8, y)) for y in (0.2, 0.35, 0.5)]  # edges at 0.1, 0.25, 0.3, 0.4, 0.45 ...
    widths = [np.full(50, W), np.full(50, W), np.full(50, wide)]
    base = _metrics(field, lines, widths)
    for eps in (1e-9, -1e-9):
        shifted = _metrics(field, [l + eps for l in lines], widths)
        assert shifted == base
    assert base["overlap"] > 0.0  # the lines 0.15 mm apart do overlap


def test_chunked_metrics_equal_the_whole_raster_sums(monkeypatch):
    """raster_metrics sums in chunks (memory); on a random raster with chunks of 7 pixels (not dividing
    the raster) it must give what the whole-array expressions of the definitions give."""
    import icfprint.slicer.quality as quality

    rng = np.random.default_rng(3)
    nx, ny = 23, 17
    passes = rng.integers(0, 4, size=(nx, ny)).astype(np.int32)
    covers = passes + rng.integers(0, 2, size=(nx, ny)).astype(np.int32) * (passes > 0)
    raster = quality.PaintedRaster(origin=(0.0, 0.0), pixel_mm=0.1, inside=rng.random((nx, ny)) < 0.7,
                                   passes=passes, error_sum=rng.random((nx, ny)) * covers, covers=covers)
    painted = passes > 0
    painted_in = painted & raster.inside
    expected = {"coverage": painted_in.sum() / raster.inside.sum(),
                "overlap": (passes[painted] - 1).sum() / painted.sum(),
                "spill": (painted & ~raster.inside).sum() / painted.sum(),
                "angle_error_deg": np.degrees((raster.error_sum[painted_in] / covers[painted_in]).mean())}
    monkeypatch.setattr(quality, "METRIC_CHUNK_PIXELS", 7)
    got = quality.raster_metrics(raster)
    for key, value in expected.items():
        assert got[key] == pytest.approx(float(value), rel=1e-12, abs=0.0), key


@pytest.mark.parametrize("covers_per_chunk", [1, 997, 20_011])
def test_paths_cut_between_chunks_paint_what_whole_paths_paint(monkeypatch, covers_per_chunk):
    """paint cuts its chunks inside paths (one serpentine path of a 40 x 40 mm square painted whole took
    3.4 GB). A pass running across a cut must stay one pass, a path's second pass over a pixel (the
    hairpin's return, a spiral's next turn) a second one: with chunks of one segment up to a few
    hundred, every count equals the paint of whole paths in one chunk, and the error sums to float32 round-off."""
    import icfprint.slicer.quality as quality

    field = D.uniform(shape=D.rect(size_mm=(10.0, 4.0)), angle_rad=0.1)
    y0 = 1.0 + 0.3 * PIXEL
    hairpin = np.vstack([_line((1.0, y0), (9.0, y0), n=120), _line((9.0, y0 + 0.1), (1.0, y0 + 0.1), n=120)])
    turns = np.linspace(0.0, 6.0 * np.pi, 400)
    spiral = np.stack([5.0 + (0.4 + 0.02 * turns) * np.cos(turns), 2.8 + (0.4 + 0.02 * turns) * np.sin(turns)], axis=1)
    pts, w, starts = _ragged([hairpin, spiral, _line((1.0, 0.5), (9.0, 0.7), n=7)])

    def painted():
        return paint(pts, w, starts, field.shape, field.angle, pixel_mm=PIXEL)

    monkeypatch.setattr(quality, "_CHUNK_COVERS", 10 ** 12)  # every path in one chunk
    whole = painted()
    monkeypatch.setattr(quality, "_CHUNK_COVERS", covers_per_chunk)
    cut = painted()
    assert np.array_equal(cut.passes, whole.passes) and np.array_equal(cut.covers, whole.covers)
    # the error sums are float32 (paint): each addition rounds to 6e-8 of the running sum, and a pixel
    # here takes at most a few dozen (k x 6e-8 for k of them; 1e-5 leaves room for 160)
    assert np.allclose(cut.error_sum, whole.error_sum, rtol=1e-5, atol=1e-9)
    assert whole.passes.max() >= 2  # the hairpin and the spiral come back over themselves
