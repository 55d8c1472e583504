"""Tests of icfprint.director: line-field semantics, constructors, grid import and its error messages."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from icfprint import director

SAMPLE = Path(__file__).resolve().parent.parent / "patterns" / "vector_slicer_arc_strip"


def line_angle_difference(a, b):
    """Distance between two line-field angles (n == -n), in [0, pi/2]."""
    d = np.mod(np.asarray(a) - np.asarray(b), np.pi)
    return np.minimum(d, np.pi - d)


def s22(y, w):
    return 0.5 * np.arccos(np.clip(2 * np.asarray(y) / w - 1, -1, 1))


# ------------------------------------------------------------------------------- line-field angle
@settings(max_examples=60, deadline=None)
@given(psi=st.floats(-50.0, 50.0))
def test_wrap_is_in_half_open_interval_and_same_line(psi):
    wrapped = float(director.wrap_line_angle(psi))
    assert -math.pi / 2 < wrapped <= math.pi / 2
    # same director: the difference is a multiple of pi (rounding of |psi| <= 50: ~1e-14)
    assert abs(math.sin(wrapped - psi)) < 1e-12


def test_wrap_endpoints():
    got = director.wrap_line_angle(np.array([np.pi / 2, -np.pi / 2, 3 * np.pi / 2, 0.0, np.pi]))
    np.testing.assert_allclose(got, [np.pi / 2, np.pi / 2, np.pi / 2, 0.0, 0.0], atol=1e-15)


def test_director_is_unit_and_sign_free():
    f = director.radial(shape=director.disk(radius_mm=3.0))
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-2, 2, (2, 200))
    n = f.director(x, y)
    assert n.shape == (200, 2)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, rtol=1e-15)
    # the representative is the one with psi in (-pi/2, pi/2]: cos psi >= 0
    assert np.all(n[:, 0] >= -1e-15)


# ---------------------------------------------------------------------------- analytic patterns
def test_arc_strip_is_S22_in_its_frame():
    f = director.arc_strip(length_mm=10.0, width_mm=2.0)
    assert f.bounds == (0.0, 0.0, 10.0, 2.0)
    y = np.linspace(0.0, 2.0, 21)
    x = np.full_like(y, 3.0)
    np.testing.assert_allclose(f.angle(x, y), director.wrap_line_angle(s22(y, 2.0)), atol=1e-15)
    # director perpendicular to the outer edge y = 0, parallel to the inner edge y = w
    assert line_angle_difference(f.angle(1.0, 0.0), np.pi / 2) < 1e-15
    assert f.angle(1.0, 2.0) == 0.0
    assert np.isnan(f.angle(-0.1, 1.0)) and np.isnan(f.angle(5.0, 2.1))
    assert f.region_index(-0.1, 1.0) == -1 and f.region_index(5.0, 1.0) == 0


def test_angles_broadcast_like_numpy():
    f = director.arc_strip(length_mm=4.0, width_mm=1.0)
    x = np.linspace(0, 4, 5)[:, None]
    y = np.linspace(0, 1, 3)[None, :]
    assert f.angle(x, y).shape == (5, 3)
    assert f.director(x, y).shape == (5, 3, 2)
    assert f.region_index(x, y).shape == (5, 3)
    assert np.ndim(f.angle(1.0, 0.5)) == 0


def test_inputs_are_not_mutated():
    f = director.arc_strip(length_mm=4.0, width_mm=1.0)
    x = np.array([1.0, 2.0])
    y = np.array([0.2, 0.7])
    xc, yc = x.copy(), y.copy()
    f.angle(x, y)
    f.director(x, y)
    np.testing.assert_array_equal(x, xc)
    np.testing.assert_array_equal(y, yc)


def test_radial_and_azimuthal_relative_to_position():
    centre = (1.0, -2.0)
    shape = director.disk(radius_mm=4.0, centre_mm=centre)
    rng = np.random.default_rng(1)
    r = rng.uniform(0.1, 3.5, 300)
    t = rng.uniform(0, 2 * np.pi, 300)
    x, y = centre[0] + r * np.cos(t), centre[1] + r * np.sin(t)
    radial = director.radial(shape=shape, centre_mm=centre).director(x, y)
    azim = director.azimuthal(shape=shape, centre_mm=centre).director(x, y)
    pos = np.stack([np.cos(t), np.sin(t)], axis=-1)
    # radial is parallel to the position vector (cross product 0), azimuthal perpendicular (dot 0)
    np.testing.assert_allclose(radial[:, 0] * pos[:, 1] - radial[:, 1] * pos[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.sum(azim * pos, axis=-1), 0.0, atol=1e-12)
    # the defect itself has a defined (arbitrary) angle, not NaN
    assert np.isfinite(director.radial(shape=shape, centre_mm=centre).angle(*centre))


def test_uniform_on_rect_and_polygon_with_hole():
    f = director.uniform(shape=director.rect(size_mm=(3.0, 2.0)), angle_rad=np.pi)  # same line as 0
    assert f.bounds == (0.0, 0.0, 3.0, 2.0)
    assert f.angle(1.0, 1.0) == 0.0
    ring = director.polygon(points_mm=[[0, 0], [4, 0], [4, 4], [0, 4]], holes_mm=[[[1, 1], [3, 1], [3, 3], [1, 3]]])
    g = director.uniform(shape=ring, angle_rad=0.3)
    assert g.shape.area == pytest.approx(12.0)
    assert np.isnan(g.angle(2.0, 2.0)) and g.angle(0.5, 2.0) == pytest.approx(0.3)
    assert g.angle(1.0, 2.0) == pytest.approx(0.3)  # hole boundary belongs to the region (closed polygon)


def test_disk_area():
    # 256-gon inscribed in the circle: area deficit (2π/256)²/6 ≈ 1.0e-4 relative
    assert director.disk(radius_mm=5.0).area == pytest.approx(np.pi * 25, rel=2e-4)


def test_shared_boundary_first_region_wins():
    a = director.DirectorRegion(polygon=shapely.box(0, 0, 1, 1), angle=lambda x, y: np.full(np.shape(x), 0.2),
                                label="a")
    b = director.DirectorRegion(polygon=shapely.box(0, -1, 1, 0), angle=lambda x, y: np.full(np.shape(x), -0.4),
                                label="b")
    f = director.DirectorField(regions=(a, b), name="two")
    assert f.angle(0.5, 0.0) == pytest.approx(0.2) and f.region_index(0.5, 0.0) == 0
    g = director.DirectorField(regions=(b, a), name="two reversed")
    assert g.angle(0.5, 0.0) == pytest.approx(-0.4)
    assert f.shape.area == pytest.approx(2.0)
    assert f.subfield("b").labels == ("b",)
    with pytest.raises(ValueError, match="labels must be among"):
        f.subfield("c")


def test_multipolygon_shape_gives_one_region_per_part():
    shape = shapely.union_all([shapely.box(0, 0, 1, 1), shapely.box(2, 0, 3, 1)])
    f = director.uniform(shape=shape, angle_rad=0.1)
    assert len(f.regions) == 2
    assert f.region_index(2.5, 0.5) == 1 and f.region_index(1.5, 0.5) == -1


@pytest.mark.parametrize("make", [
    lambda: director.uniform(shape=shapely.Polygon(), angle_rad=0.0),
    lambda: director.uniform(shape=shapely.Polygon([(0, 0), (1, 1), (1, 0), (0, 1)]), angle_rad=0.0),  # bow tie
    lambda: director.uniform(shape=shapely.LineString([(0, 0), (1, 1)]), angle_rad=0.0),
    lambda: director.uniform(shape=director.rect(size_mm=(1, 1)), angle_rad=float("nan")),
    lambda: director.rect(size_mm=(0.0, 1.0)),
    lambda: director.disk(radius_mm=-1.0),
    lambda: director.disk(radius_mm=1.0, centre_mm=(0.0,)),
    lambda: director.polygon(points_mm=[[0, 0], [1, 0]]),
    lambda: director.arc_strip(length_mm=float("inf"), width_mm=1.0),
    lambda: director.arc_strip(length_mm=1.0, width_mm=0.0),
    lambda: director.DirectorField(regions=(), name="empty"),
])
def test_bad_shapes_and_parameters_raise(make):
    with pytest.raises(ValueError):
        make()


# ------------------------------------------------------------------------------------ grid patterns
def test_grid_interpolates_the_line_field_across_the_wrap():
    """θ alternating between +π/2 − ε and −π/2 + ε is one director, ≈ π/2; averaging θ would give 0."""
    eps = 1e-3
    theta = np.where((np.arange(4)[:, None] + np.arange(4)[None, :]) % 2 == 0, np.pi / 2 - eps, -np.pi / 2 + eps)
    f = director.from_grid(theta=theta, mask=np.ones((4, 4), bool), pixel_mm=1.0, origin_mm=(0.0, 0.0))
    x, y = np.meshgrid(np.linspace(0, 3, 13), np.linspace(0, 3, 13), indexing="ij")
    # the interpolated line lies between the two samples, within eps of π/2 (mod π)
    assert np.max(line_angle_difference(f.angle(x, y), np.pi / 2)) <= eps + 1e-12


def test_grid_pixel_squares_and_frame():
    mask = np.zeros((5, 4), bool)
    mask[1:4, 1:3] = True
    mask[0, 0] = True  # touches the block at a corner only: a separate polygon part
    f = director.from_grid(theta=np.zeros((5, 4)), mask=mask, pixel_mm=0.5, origin_mm=(10.0, 20.0))
    assert f.shape.area == pytest.approx(7 * 0.25)
    assert f.bounds == pytest.approx((10.0 - 0.25, 20.0 - 0.25, 10.0 + 3.5 * 0.5, 20.0 + 2.5 * 0.5))
    # pixel [i, j] is centred at origin + (i, j) * pixel
    assert f.region_index(10.0 + 2 * 0.5, 20.0 + 1 * 0.5) >= 0
    assert f.region_index(10.0 + 4 * 0.5, 20.0 + 1 * 0.5) == -1
    assert len(f.regions) == 2


def test_grid_interpolation_converges_for_smooth_fields():
    """Bilinear interpolation of (cos 2θ, sin 2θ) is second order: halving the pixel quarters the error."""
    def theta_of(x, y):
        return 0.8 * np.sin(x) + 0.5 * np.cos(1.3 * y) + 1.2  # crosses π/2 inside the domain

    rng = np.random.default_rng(2)
    xs, ys = rng.uniform(0.5, 3.5, (2, 500))
    errors = []
    for pixel in (0.1, 0.05):
        n = int(round(4.0 / pixel)) + 1
        gx, gy = np.meshgrid(np.arange(n) * pixel, np.arange(n) * pixel, indexing="ij")
        f = director.from_grid(theta=theta_of(gx, gy), mask=np.ones((n, n), bool), pixel_mm=pixel,
                               origin_mm=(0.0, 0.0))
        errors.append(np.max(line_angle_difference(f.angle(xs, ys), theta_of(xs, ys))))
    assert 3.0 < errors[0] / errors[1] < 5.0
    assert errors[1] < 2e-3  # (h²/8)·|θ''| with h = 0.05, |θ''| <~ 1.6: ~5e-4 (plus the 2θ coupling)


def test_grid_near_edge_uses_only_mask_pixels():
    theta = np.full((3, 3), 0.4)
    theta[:, 2] = -1.2  # outside the mask: must not leak into the edge interpolation
    mask = np.ones((3, 3), bool)
    mask[:, 2] = False
    f = director.from_grid(theta=theta, mask=mask, pixel_mm=1.0, origin_mm=(0.0, 0.0))
    assert f.angle(1.0, 1.5) == pytest.approx(0.4, abs=1e-15)
    assert np.isnan(f.angle(1.0, 1.6))


@pytest.mark.parametrize("kwargs, message", [
    (dict(theta=np.zeros((3, 3)), mask=np.zeros((3, 3), bool)), "no pixel"),
    (dict(theta=np.zeros((3, 3)), mask=np.ones((3, 2), bool)), "shape"),
    (dict(theta=np.full((3, 3), np.nan), mask=np.ones((3, 3), bool)), "finite"),
    (dict(theta=np.full((3, 3), np.inf), mask=np.ones((3, 3), bool)), "finite"),
    (dict(theta=np.zeros(3), mask=np.ones(3, bool)), "2-D"),
])
def test_from_grid_rejects_bad_input(kwargs, message):
    with pytest.raises(ValueError, match=message):
        director.from_grid(pixel_mm=1.0, origin_mm=(0, 0), **kwargs)


def test_nan_outside_the_mask_is_fine():
    theta = np.full((3, 3), np.nan)
    theta[1, 1] = 0.3
    mask = np.zeros((3, 3), bool)
    mask[1, 1] = True
    f = director.from_grid(theta=theta, mask=mask, pixel_mm=1.0, origin_mm=(0, 0))
    assert f.angle(1.0, 1.2) == pytest.approx(0.3)


def test_load_npz_round_trip_and_errors(tmp_path):
    theta = np.linspace(-1.5, 1.5, 12).reshape(4, 3)
    path = tmp_path / "p.npz"
    np.savez(path, theta=theta, mask=np.ones((4, 3), bool), pixel_mm=0.2, origin_mm=np.array([1.0, 2.0]))
    f = director.load_npz(path)
    assert f.angle(1.0 + 3 * 0.2, 2.0 + 2 * 0.2) == pytest.approx(theta[3, 2])
    bad = tmp_path / "bad.npz"
    np.savez(bad, theta=theta, mask=np.ones((4, 3), bool), pixel_mm=0.2)
    with pytest.raises(ValueError, match="origin_mm"):
        director.load_npz(bad)
    with pytest.raises(ValueError, match="does not exist"):
        director.load_npz(tmp_path / "missing.npz")
    nan_inside = tmp_path / "nan.npz"
    np.savez(nan_inside, theta=np.full((2, 2), np.nan), mask=np.ones((2, 2), bool), pixel_mm=0.2, origin_mm=[0, 0])
    with pytest.raises(ValueError, match="nan.npz"):
        director.load_npz(nan_inside)


def test_vector_slicer_sample_lands_as_the_arc_strip():
    f = director.load_vector_slicer(SAMPLE, line_width_mm=0.2)
    pixel = 0.2 / (2 * 2.5)
    # the shape is the union of pixel squares centred on x = 0..9.96, y = 0..2: within half a pixel of
    # the 10 x 2 mm strip at (0, 0)-(10, 2)
    np.testing.assert_allclose(f.bounds, (0.0, 0.0, 10.0, 2.0), atol=pixel / 2 + 1e-12)
    # at pixel centres the field is S22 (the CSV stores 8 decimals)
    i, j = np.meshgrid(np.arange(250), np.arange(51), indexing="ij")
    x, y = i * pixel, j * pixel
    assert np.max(line_angle_difference(f.angle(x, y), s22(y, 2.0))) < 1e-7
    # between centres, away from the edges where ψ' = ∞, bilinear interpolation is second order:
    # (h²/8)|ψ''| with h = 0.04 and |ψ''| <~ 1.5/mm² at 0.2 mm from an edge: ~3e-4
    rng = np.random.default_rng(4)
    xs, ys = rng.uniform(0.0, 9.9, 400), rng.uniform(0.2, 1.8, 400)
    assert np.max(line_angle_difference(f.angle(xs, ys), s22(ys, 2.0))) < 1e-3


def _write_folder(folder: Path, shape, theta, config="PrintRadius 2.5\n"):
    folder.mkdir()
    (folder / "shape.csv").write_text("\n".join(",".join(str(v) for v in row) for row in shape) + "\n")
    if theta is not None:
        (folder / "theta_field.csv").write_text("\n".join(",".join(f"{v:.8f}" for v in row) for row in theta) + "\n")
    if config is not None:
        (folder / "config.txt").write_text(config)
    return folder


def test_vector_slicer_errors(tmp_path):
    shape = [[0, 0, 0], [0, 1, 1], [0, 1, 1]]
    theta = [[0.0, 0.0, 0.0], [0.0, 0.1, 0.2], [0.0, 0.3, 0.4]]
    ok = _write_folder(tmp_path / "ok", shape, theta)
    f = director.load_vector_slicer(ok, line_width_mm=0.2)
    assert f.angle(0.0, 0.0) == pytest.approx(0.1)  # first masked pixel lands at (0, 0)
    with pytest.raises(ValueError, match="does not exist"):
        director.load_vector_slicer(tmp_path / "nowhere", line_width_mm=0.2)
    with pytest.raises(ValueError, match="line_width_mm"):
        director.load_vector_slicer(ok, line_width_mm=0.0)
    ragged = _write_folder(tmp_path / "ragged", shape, [[0.0, 0.0], [0.0, 0.1, 0.2], [0.0, 0.3, 0.4]])
    with pytest.raises(ValueError, match="theta_field.csv.*columns"):
        director.load_vector_slicer(ragged, line_width_mm=0.2)
    small = _write_folder(tmp_path / "small", shape, [[0.0, 0.0, 0.0], [0.0, 0.1, 0.2]])
    with pytest.raises(ValueError, match="shape"):
        director.load_vector_slicer(small, line_width_mm=0.2)
    no_radius = _write_folder(tmp_path / "noradius", shape, theta, config="SeedSpacing 5\n")
    with pytest.raises(ValueError, match="PrintRadius"):
        director.load_vector_slicer(no_radius, line_width_mm=0.2)
    no_config = _write_folder(tmp_path / "noconfig", shape, theta, config=None)
    with pytest.raises(ValueError, match="config.txt"):
        director.load_vector_slicer(no_config, line_width_mm=0.2)
    no_theta = _write_folder(tmp_path / "notheta", shape, None)
    with pytest.raises(ValueError, match="theta_field.csv"):
        director.load_vector_slicer(no_theta, line_width_mm=0.2)
    empty = _write_folder(tmp_path / "empty", [[0, 0], [0, 0]], [[0.0, 0.0], [0.0, 0.0]])
    with pytest.raises(ValueError, match="no pixel"):
        director.load_vector_slicer(empty, line_width_mm=0.2)


def test_vector_slicer_files_with_a_byte_order_mark_are_read(tmp_path):
    """Spreadsheets save CSV as UTF-8 with a byte-order mark: such files were refused as 'line 1: not a
    comma-separated list of numbers' (CLI fuzz). They load to the same field as without one."""
    shape = [[0, 0, 0], [0, 1, 1], [0, 1, 1]]
    theta = [[0.0, 0.0, 0.0], [0.0, 0.1, 0.2], [0.0, 0.3, 0.4]]
    plain = director.load_vector_slicer(_write_folder(tmp_path / "plain", shape, theta), line_width_mm=0.2)
    marked = _write_folder(tmp_path / "marked", shape, theta)
    for name in ("shape.csv", "theta_field.csv", "config.txt"):
        (marked / name).write_bytes(b"\xef\xbb\xbf" + (marked / name).read_bytes())
    with_mark = director.load_vector_slicer(marked, line_width_mm=0.2)
    x, y = np.meshgrid(np.linspace(0.0, 0.08, 5), np.linspace(0.0, 0.08, 5))
    assert with_mark.bounds == plain.bounds
    np.testing.assert_array_equal(with_mark.angle(x, y), plain.angle(x, y))


def test_grid_values_outside_the_mask_are_not_read(recwarn):
    """Review: theta = 1e308 or inf outside the mask (where it means nothing) overflowed cos(2 theta) with
    RuntimeWarnings on stderr. The field is the same as with zeros there, and nothing is warned."""
    mask = np.ones((20, 8), dtype=bool)
    mask[0, :2] = False
    garbage = np.zeros((20, 8))
    garbage[0, 0], garbage[0, 1] = 1e308, np.inf
    f, g = (director.from_grid(theta=t + np.where(mask, 0.3, 0.0), mask=mask, pixel_mm=0.1, origin_mm=(0.0, 0.0))
            for t in (garbage, np.zeros((20, 8))))
    x, y = np.meshgrid(np.linspace(0.0, 1.9, 7), np.linspace(0.0, 0.7, 5))
    np.testing.assert_array_equal(f.angle(x, y), g.angle(x, y))
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_pattern_text_that_is_not_utf8_names_the_file_and_line(tmp_path):
    """Review: the decode error gave the byte offset within the decoder's chunk (20 001 ASCII bytes and
    then 0xff read as 'byte 3617'). It names the line now, counted in the file."""
    shape = [[1, 1], [1, 1]]
    folder = _write_folder(tmp_path / "latin", shape, [[0.0, 0.0], [0.0, 0.0]])
    (folder / "theta_field.csv").write_bytes(b"0,0\n" * 5000 + b"0,\xff\n")
    with pytest.raises(ValueError, match=r"theta_field.csv' line 5001 is not UTF-8 text"):
        director.load_vector_slicer(folder, line_width_mm=0.2)


def test_vector_slicer_angles_out_of_range_name_their_file(tmp_path):
    """Review: the angle-range error from from_grid reached the user without the CSV's name."""
    folder = _write_folder(tmp_path / "huge", [[1, 1], [1, 1]], [[0.0, 0.0], [0.0, 1e7]])
    with pytest.raises(ValueError, match=r"theta_field.csv': theta must be an angle in radians within"):
        director.load_vector_slicer(folder, line_width_mm=0.2)


def test_vector_slicer_xy_fields(tmp_path):
    folder = _write_folder(tmp_path / "xy", [[1, 1], [1, 1]], None)
    ang = np.array([[0.1, 0.2], [1.4, -1.5]])
    (folder / "xField.csv").write_text("\n".join(",".join(f"{v:.12f}" for v in r) for r in np.cos(ang)))
    (folder / "yField.csv").write_text("\n".join(",".join(f"{v:.12f}" for v in r) for r in np.sin(ang)))
    f = director.load_vector_slicer(folder, line_width_mm=0.2)
    assert f.angle(0.04, 0.04) == pytest.approx(-1.5, abs=1e-9)


def test_vector_slicer_xy_fields_with_a_zero_vector_inside_the_shape_are_refused(tmp_path):
    """A zero vector has no director (arctan2(0, 0) = 0 printed it along x: audit); outside the shape it
    does not matter."""
    folder = _write_folder(tmp_path / "xy", [[1, 1], [1, 0]], None)
    (folder / "xField.csv").write_text("1,1\n0,0\n")
    (folder / "yField.csv").write_text("0,1\n0,0\n")
    with pytest.raises(ValueError, match=r"both 0 at 1 pixels inside the shape \(the first at row 1, column 0\)"):
        director.load_vector_slicer(folder, line_width_mm=0.2)
    (folder / "shape.csv").write_text("1,1\n0,0\n")
    f = director.load_vector_slicer(folder, line_width_mm=0.2)
    assert f.angle(0.0, 0.04) == pytest.approx(math.pi / 4, abs=1e-9)


@pytest.mark.parametrize("x, y, named", [("inf,1", "0,1", "xField.csv"), ("1,1", "0,nan", "yField.csv")])
def test_vector_slicer_xy_fields_name_the_file_with_a_non_finite_value(tmp_path, x, y, named):
    """Review: arctan2 of an inf is finite, so an inf in xField was accepted, and a NaN in yField was
    blamed on xField."""
    folder = _write_folder(tmp_path / "xy", [[1, 1], [1, 1]], None)
    (folder / "xField.csv").write_text(f"{x}\n1,1\n")
    (folder / "yField.csv").write_text(f"{y}\n0,0\n")
    with pytest.raises(ValueError, match=rf"{named}' has non-finite values inside the shape"):
        director.load_vector_slicer(folder, line_width_mm=0.2)


def test_grid_fast_containment_agrees_with_the_pixel_polygon():
    """The mask lookup used for grid regions must cover exactly the closed union of pixel squares."""
    rng = np.random.default_rng(3)
    mask = rng.random((30, 20)) < 0.6  # many components, holes and corner contacts
    f = director.from_grid(theta=rng.normal(size=(30, 20)), mask=mask, pixel_mm=0.1, origin_mm=(1.0, 2.0))
    x = 1.0 + rng.uniform(-0.2, 3.2, 50000)
    y = 2.0 + rng.uniform(-0.2, 2.2, 50000)
    # put a third of the points exactly on pixel edges in x, and some on edges in y too (corners)
    x[:15000] = 1.0 + (np.round((x[:15000] - 1.0) / 0.1 - 0.5) + 0.5) * 0.1
    y[10000:20000] = 2.0 + (np.round((y[10000:20000] - 2.0) / 0.1 - 0.5) + 0.5) * 0.1
    for region in f.regions:
        np.testing.assert_array_equal(region.covers_xy(x, y), shapely.intersects_xy(region.polygon, x, y))
    assert len(f.regions) > 5


@pytest.mark.parametrize("make", [
    lambda: director.arc_strip(length_mm=5.0, width_mm=2.0),
    lambda: director.radial(shape=director.disk(radius_mm=2.0, centre_mm=(1.0, 0.5)), centre_mm=(1.0, 0.5)),
    lambda: director.load_vector_slicer(SAMPLE, line_width_mm=0.2),
])
def test_rigid_transform_moves_polygons_and_turns_directors(make):
    field = make()
    angle, offset = 0.7, (3.0, -1.0)
    moved = director.rigid_transform(field, angle_rad=angle, offset_mm=offset)
    assert moved.shape.area == pytest.approx(field.shape.area, rel=1e-12)
    rng = np.random.default_rng(6)
    xmin, ymin, xmax, ymax = field.bounds
    x, y = rng.uniform(xmin, xmax, 2000), rng.uniform(ymin, ymax, 2000)
    c, s = np.cos(angle), np.sin(angle)
    X, Y = c * x - s * y + offset[0], s * x + c * y + offset[1]
    np.testing.assert_array_equal(moved.region_index(X, Y) >= 0, field.region_index(x, y) >= 0)
    inside = field.region_index(x, y) >= 0
    # the moved director is the original turned by the rotation (as lines); rounding of the inverse map
    # moves points by ~1e-15 mm, and |∇ψ| stays below ~1e2/mm away from the arc strip's edges
    diff = line_angle_difference(moved.angle(X, Y)[inside], field.angle(x, y)[inside] + angle)
    assert np.max(diff) < 1e-9
    with pytest.raises(ValueError, match="angle_rad"):
        director.rigid_transform(field, angle_rad=float("nan"))


def test_constant_angle_function_broadcasts_and_a_wrong_shape_is_named():
    """A region's angle function may return a number for a constant field (it failed with 'cannot
    reshape array of size 1'); an array of the wrong size is refused with the region's name."""
    square = shapely.box(0.0, 0.0, 2.0, 2.0)
    field = director.DirectorField(regions=(director.DirectorRegion(polygon=square, angle=lambda x, y: 0.3,
                                                                    label="flat"),), name="constant")
    x = np.array([0.5, 1.0, 1.5])
    assert np.allclose(field.angle(x, x), 0.3)
    bad = director.DirectorField(regions=(director.DirectorRegion(polygon=square, angle=lambda x, y: np.zeros(2),
                                                                  label="broken"),), name="bad")
    with pytest.raises(ValueError, match="angle function of region 'broken' must return one angle per point"):
        bad.angle(x, x)
