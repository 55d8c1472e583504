"""The written G-code, read back by an independent parser and painted by an independent rasteriser, prints
what the report's slice section says it prints (issue 6's "checked by": patterns outside the examples,
G-code parsed and rasterised with Vector Slicer's definitions).

The reader (gcodeparser) takes only what a printer would: G1 moves that extrude (Marlin: E > 0, the
width read back from E by the formula in the file's header; Hyrel: the E flag, the width from M221 W),
minus the bed origin written in the header. The painter is written apart from
``icfprint.slicer.quality`` and simpler: full loops over segments, each segment a rectangle of its
read-back width (constant along the segment, as E per segment prints it, and as the slicer's raster
paints it: ``toolpaths.printed_segment_width``) plus the round join's sector on the outer side of each
turn, a pixel counted once per path (no path here comes back over itself), the error at a pixel the mean
over the segments covering it. Measured differences on the four cases below (and on the odd layer of
the three with two layers): coverage up to 0.06 %, overlap 0.10 %, spill 0.07 %, error 0.02 deg (before
the slicer's raster painted the printed widths, a taper between vertices, the variable-width radial
disk differed by 0.18 % coverage and 0.15 % overlap). The tolerances (0.3 %, 0.3 %, 0.2 %, 0.05 deg)
leave room for the pixel phase, which moves small shapes by up to 0.4 % coverage (fuzz round 8), but
stay far below the defects they guard against (a zero-length path: 50 % coverage; a ring printed
thrice: +8 % overlap).
"""
from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
import shapely
from gcodeparser import parse_gcode_lines
from shapely.geometry import Point, Polygon

from icfprint.cli import main

PIXEL = 0.2 / 9  # line width / 9, as the issue defines it
COVERAGE_TOL = 0.003
OVERLAP_TOL = 0.003
SPILL_TOL = 0.002
ERROR_TOL_DEG = 0.05


def read_extrusions(text: str, layer: int = 0) -> list[np.ndarray]:
    """Extruded paths of printed layer ``layer`` (the layer-th height that is printed at), each (n, 3):
    x, y in the pattern's frame and the width (mm) of the segment ending at that vertex (row 0 repeats
    row 1's)."""
    dialect = re.search(r"^; dialect: (\S+)", text, re.M).group(1)
    ox, oy = (float(v) for v in re.search(r"origin on the bed: \[([-0-9.]+), ([-0-9.]+)\] mm", text).groups())
    if dialect == "marlin":
        bore = float(re.search(r"E = line volume / ([0-9.]+) mm2", text).group(1))
        flow = float(re.search(r"x flow ([0-9.]+),", text).group(1))
        height = float(re.search(r"first layer ([0-9.]+) mm", text).group(1))
    x = y = z = 0.0
    width = None
    heights = []  # the heights printed at, in order
    paths, current = [], []
    for line in parse_gcode_lines(text, include_comments=False):
        command, params = line.command, line.params
        if command == ("M", 221):  # Hyrel: one width per file
            width = float(params["W"])
        if command not in (("G", 0), ("G", 1)):
            continue
        nx, ny, nz = (float(params.get(a, v)) for a, v in (("X", x), ("Y", y), ("Z", z)))
        length = math.hypot(nx - x, ny - y)
        e = float(params.get("E", 0.0))
        extrudes = command == ("G", 1) and e > 0.0 and length > 0.0
        assert not (command == ("G", 0) and "E" in params), "a travel move extrudes"
        if extrudes:
            if nz not in heights:
                heights.append(nz)
            if heights.index(nz) == layer:
                if dialect == "marlin":
                    # the layer height above the one below (the first layer's from the header)
                    h = height if layer == 0 else nz - heights[layer - 1]
                    area = e * bore / (length * flow)
                    width = h + (area - math.pi * h ** 2 / 4.0) / h
                if not current:
                    current = [[x - ox, y - oy, width]]
                current.append([nx - ox, ny - oy, width])
        elif length > 0.0 or nz != z or e < 0.0:
            # a travel, a layer change or a retraction ends a path (two paths may meet at one point, as
            # the radial fan's rays at its centre: then only the retraction between them tells)
            if len(current) > 1:
                paths.append(np.array(current))
            current = []
        x, y, z = nx, ny, nz
    if len(current) > 1:
        paths.append(np.array(current))
    return paths


def paint_metrics(paths, shape, angle) -> dict:
    """coverage, overlap, spill, error (deg) of ``paths`` over ``shape`` (module doc's painter)."""
    xmin, ymin, xmax, ymax = shape.bounds
    margin = 0.5
    # pixel centres an irrational fraction off the shape's bounds (none on an axis-aligned edge)
    xs = np.arange(xmin - margin, xmax + margin, PIXEL) + 0.382 * PIXEL
    ys = np.arange(ymin - margin, ymax + margin, PIXEL) + 0.382 * PIXEL
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    inside = shapely.contains_xy(shape, X, Y)
    psi = angle(X, Y)
    passes = np.zeros(X.shape, dtype=int)
    error_sum = np.zeros(X.shape)
    covers = np.zeros(X.shape, dtype=int)
    for path in paths:
        hit = np.zeros(X.shape, dtype=bool)
        xy, width = path[:, :2], path[1:, 2]
        step = np.diff(xy, axis=0)
        unit = step / np.linalg.norm(step, axis=1)[:, None]
        for k in range(len(step)):
            (x0, y0), (dx, dy), w = xy[k], step[k], width[k]
            reach = 0.5 * w
            box = (slice(max(int((min(x0, x0 + dx) - reach - xs[0]) / PIXEL), 0),
                         int((max(x0, x0 + dx) + reach - xs[0]) / PIXEL) + 2),
                   slice(max(int((min(y0, y0 + dy) - reach - ys[0]) / PIXEL), 0),
                         int((max(y0, y0 + dy) + reach - ys[0]) / PIXEL) + 2))
            px, py = X[box] - x0, Y[box] - y0
            t = (px * dx + py * dy) / (dx * dx + dy * dy)
            across = np.abs(px * unit[k, 1] - py * unit[k, 0])
            covered = (t >= 0.0) & (t <= 1.0) & (across <= reach)  # the segment's rectangle
            if k + 1 < len(step):
                # the round join at its end, on the outer side of the turn: past this segment's end and
                # behind the next one's start, within the half width of the end
                ex, ey = px - dx, py - dy
                covered |= ((ex * unit[k, 0] + ey * unit[k, 1] > 0.0) & (ex * unit[k + 1, 0] + ey * unit[k + 1, 1] < 0.0)
                            & (np.hypot(ex, ey) <= reach))
            turn = np.mod(math.atan2(dy, dx) - psi[box] + 0.5 * np.pi, np.pi) - 0.5 * np.pi
            error_sum[box] += np.where(covered & np.isfinite(turn), np.abs(turn), 0.0)
            covers[box] += covered
            hit[box] |= covered
        passes += hit
    painted = passes > 0
    painted_in = painted & inside
    return {"coverage": painted_in.sum() / inside.sum(),
            "overlap": (passes.sum() - painted.sum()) / painted.sum(),
            "spill": (painted & ~inside).sum() / painted.sum(),
            "angle_error_deg": math.degrees((error_sum[painted_in] / covers[painted_in]).sum() / painted_in.sum())}


def _uniform_angle(deg):
    return lambda x, y: np.full(np.shape(x), math.radians(deg))


L_SHAPE = [[0.0, 0.0], [5.0, 0.0], [5.0, 2.0], [2.0, 2.0], [2.0, 4.0], [0.0, 4.0]]
HOLE = [[0.6, 0.6], [1.4, 0.6], [1.4, 1.4], [0.6, 1.4]]

CASES = {
    # an L-shaped plate with a square hole, a uniform director at 30 deg, Marlin, constant width (bent)
    "uniform_l_marlin": (
        {"pattern": {"kind": "uniform", "angle_deg": 30.0, "layers": 2, "layer_height_mm": 0.1,
                     "shape": {"kind": "polygon", "points_mm": L_SHAPE, "holes_mm": [HOLE]}},
         "printer": {"profile": "marlin"}},
        Polygon(L_SHAPE, [HOLE]), _uniform_angle(30.0)),
    # a radial disk (+1 defect), Hyrel, constant width
    "radial_hyrel": (
        {"pattern": {"kind": "radial", "layers": 2, "layer_height_mm": 0.1,
                     "shape": {"kind": "disk", "radius_mm": 2.5}},
         "printer": {"profile": "hyrel-30m"}},
        Point(0.0, 0.0).buffer(2.5, quad_segs=64), lambda x, y: np.arctan2(y, x)),
    # a radial disk at variable width, Marlin: the fan of rays (``slicer.fan``), their widths read back
    "radial_marlin_variable": (
        {"pattern": {"kind": "radial", "layers": 2, "layer_height_mm": 0.1,
                     "shape": {"kind": "disk", "radius_mm": 2.5}},
         "slice": {"variable_width": True}, "printer": {"profile": "marlin"}},
        Point(0.0, 0.0).buffer(2.5, quad_segs=64), lambda x, y: np.arctan2(y, x)),
    # a radial rect about its corner (a scene's rect has its corner at the origin), variable width: a fan
    # turned to keep its rays off the two sides, the offset layer's rays on them left out
    "radial_corner_marlin_variable": (
        {"pattern": {"kind": "radial", "layers": 2, "layer_height_mm": 0.1,
                     "shape": {"kind": "rect", "size_mm": [4.0, 4.0]}},
         "slice": {"variable_width": True}, "printer": {"profile": "marlin"}},
        shapely.box(0.0, 0.0, 4.0, 4.0), lambda x, y: np.arctan2(y, x)),
    # the same rect with the defect moved to its middle by [pattern] centre_mm, constant width, Hyrel
    "radial_centred_hyrel": (
        {"pattern": {"kind": "radial", "layers": 1, "layer_height_mm": 0.1, "centre_mm": [2.0, 2.0],
                     "shape": {"kind": "rect", "size_mm": [4.0, 4.0]}},
         "printer": {"profile": "hyrel-30m"}},
        shapely.box(0.0, 0.0, 4.0, 4.0), lambda x, y: np.arctan2(y - 2.0, x - 2.0)),
    # an arc strip psi = arccos(2y/w - 1) / 2 (S22), Marlin, variable width (the width read back from E)
    "arc_marlin_variable": (
        {"pattern": {"kind": "arc_strip", "layers": 1, "layer_height_mm": 0.1,
                     "shape": {"kind": "rect", "size_mm": [5.0, 1.5]}},
         "slice": {"variable_width": True}, "printer": {"profile": "marlin"}},
        None, None),
}


def _write_scene(path, name, body) -> None:
    import tomli_w

    path.write_text(tomli_w.dumps({"name": name, "material": {"preset": "thermal"}, **body,
                                   "outputs": {"want": ["gcode"]}}))


@pytest.mark.parametrize("name, layer", [(name, 0) for name in sorted(CASES)]
                         + [("uniform_l_marlin", 1), ("radial_hyrel", 1), ("radial_marlin_variable", 1),
                            ("radial_corner_marlin_variable", 1)])
def test_gcode_read_back_prints_what_the_report_says(tmp_path, name, layer):
    """Layer 0 against the report's slice section; layer 1 (re-sliced half a spacing over) against its
    ``offset_layer`` (on Marlin its widths read back with the layer height above layer 0)."""
    body, shape, angle = CASES[name]
    scene = tmp_path / f"{name}.toml"
    _write_scene(scene, name, body)
    assert main(["run", str(scene), "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / f"{name}.json").read_text())["slice"]
    paths = read_extrusions((tmp_path / f"{name}.gcode").read_text(), layer)
    if shape is None:  # the arc strip: its shape and S22 from the rect the scene gave, independently
        w = 1.5
        shape = shapely.box(0.0, 0.0, 5.0, w)
        angle = lambda x, y: 0.5 * np.arccos(np.clip(2.0 * y / w - 1.0, -1.0, 1.0))  # noqa: E731
        ys = np.concatenate([p[:, 1] for p in paths])
        assert ys.min() > -0.2 and ys.max() < w + 0.2, "the arc strip is not at y in [0, w]"
    if layer == 0:
        assert len(paths) == report["paths_per_layer"][0]
    else:
        assert len(paths) == report["paths_per_layer"][1]
        report = report["offset_layer"]
    measured = paint_metrics(paths, shape, angle)
    assert abs(measured["coverage"] - report["coverage"]) <= COVERAGE_TOL
    assert abs(measured["overlap"] - report["overlap"]) <= OVERLAP_TOL
    assert abs(measured["spill"] - report["spill"]) <= SPILL_TOL
    assert abs(measured["angle_error_deg"] - report["angle_error_deg"]) <= ERROR_TOL_DEG
