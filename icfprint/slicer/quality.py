"""Print quality of toolpaths, measured on a pixel raster with Vector Slicer's definitions.

Definitions (issue 6), for one layer:

* pixels are squares of side ``line width / 9``; a pixel is *in the shape* if its centre is;
* each path is painted as the band of its line width around its centre line: per segment the
  rectangle of half-width w/2, w the width the segment prints (``toolpaths.printed_segment_width``:
  E per move meters one width, the mean of its two vertices', so variable width paints the steps the
  G-code lays, not a taper), plus at each interior vertex the round join's circular sector on the
  outer side of the turn, flat ends at the path's first and last vertex: for constant w exactly
  shapely's ``buffer(w/2, cap_style="flat", join_style="round")``. Flat ends are the issue's "band of
  its line width". Vector Slicer's own fill matrix also stamps a half disc on each end (read in its
  v0.7.2 source). ``paint(round_ends=True)`` paints that way: icfprint's constant-width defaults then
  score up to 1.6 % more coverage and 1.8 % more overlap (``bench_slicer.py --round-ends``);
* *times painted*: for each pixel and path, the number of separate passes of that path over the pixel.
  A pass is a maximal run of consecutive segments of the path that all cover the pixel; a pixel covered
  by two consecutive segments at a joint is one pass, a path that comes back over the pixel later (a
  U-turn tighter than its width, a spiral) is a second pass. Links are segments like any other;
* coverage = in-shape pixels painted at least once / in-shape pixels;
* overlap = sum over painted pixels (inside or outside the shape) of (times painted - 1) / painted pixels;
* spill = painted pixels outside the shape / painted pixels;
* director error = mean over painted in-shape pixels of the pixel's mean, over the (pixel, segment)
  covers, of the angle in [0, 90] deg between the segment's direction and the target director at the
  pixel centre.

Everything is vectorised per chunk of segments (cut inside paths too): candidate pixels are a square
stencil around each (sub-)segment, tested against the capsule; passes are counted by sorting the covers
of a chunk by (pixel, segment index) and counting starts of runs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from ..director import boundary_rings, wrap_line_angle
from ..toolpaths import printed_segment_width

PIXELS_PER_LINE = 9  # Vector Slicer's raster: pixel = line width / 9
PIXEL_PHASE = (5 ** 0.5 - 1) / 2  # pixel centres' offset from the raster's corner (pixels), see paint
MAX_PIXELS = 6.0e7  # int32 passes + int32 covers + float32 error sums + bool inside: 0.8 GB
# candidate (pixel, segment) pairs per chunk: ~ 15 temporaries x 2 MB. A 100 mm radial square's raster
# peaked at 0.43 GB traced with 1 M, 0.36 GB with 250 k or 125 k, in the same 16-18 s
_CHUNK_COVERS = 250_000


@dataclass(frozen=True, kw_only=True, eq=False)
class PaintedRaster:
    origin: tuple[float, float]  # centre of pixel [0, 0], mm
    pixel_mm: float
    inside: np.ndarray  # (nx, ny) bool
    passes: np.ndarray  # (nx, ny) int, times painted
    error_sum: np.ndarray  # (nx, ny) float32, sum of director errors (rad) of the covers of each pixel
    covers: np.ndarray  # (nx, ny) int, number of (pixel, segment) covers


def raster_margin_mm(widest_mm: float, pixel_mm: float) -> float:
    """The margin ``paint`` lays round the paths' box: the widest line and two pixels."""
    return widest_mm + 2.0 * pixel_mm


def raster_pixels(width_mm: float, height_mm: float, pixel_mm: float, margin_mm: float) -> float:
    """About how many pixels ``paint`` lays over a box of width x height mm with ``margin_mm`` round it
    (to within a pixel's row and column: where the raster starts is fixed by ``PIXEL_PHASE``)."""
    return ((width_mm + 2.0 * margin_mm) / pixel_mm + 2.0) * ((height_mm + 2.0 * margin_mm) / pixel_mm + 2.0)


def raster_too_large(width_mm: float, height_mm: float, pixels: float, pixel_mm: float, margin_mm: float) -> str:
    """The error for a quality raster over MAX_PIXELS: what would fit, in the scene's own keys (the
    margin scales with the line width, as the widest line and two pixels do)."""
    line_width = PIXELS_PER_LINE * pixel_mm
    if not (math.isfinite(pixels) and math.isfinite(width_mm) and math.isfinite(height_mm)):
        return f"quality raster of {pixels:.3g} pixels: the part's bounds are not finite"
    margin_ratio = margin_mm / line_width

    def fits(width: float, side_x: float, side_y: float) -> bool:
        pixel = width / PIXELS_PER_LINE
        return raster_pixels(side_x, side_y, pixel, margin_ratio * width) <= MAX_PIXELS

    # pixels scale with (size / pixel)^2: from that estimate, the least line width (to a micrometre) and the
    # largest square (to a millimetre) that fit
    least = math.ceil(line_width * math.sqrt(pixels / MAX_PIXELS) * 1000.0) / 1000.0
    while not fits(least, width_mm, height_mm):
        least += 0.001
    side = math.floor(math.sqrt(MAX_PIXELS) * pixel_mm)
    while side > 1 and not fits(line_width, side, side):
        side -= 1
    return (f"quality raster of {pixels:.3g} pixels of {pixel_mm:.3g} mm (slice.line_width_mm / {PIXELS_PER_LINE}) "
            f"exceeds {MAX_PIXELS:.0e}: a {width_mm:.4g} x {height_mm:.4g} mm part needs slice.line_width_mm >= "
            f"{least:.3f} mm (and slice.spacing_mm to match), or at slice.line_width_mm = {line_width:g} mm a part "
            f"within {side:g} x {side:g} mm")


def rasterise_polygon(shape, origin: tuple[float, float], pixel: float, size: tuple[int, int]) -> np.ndarray:
    """Boolean mask of pixel centres inside a shapely (Multi)Polygon, by even-odd scanline fill.

    Each pixel row crosses every ring edge at most once; the sorted crossings of a row pair up into
    inside spans (holes are rings too, so even-odd handles them).
    """
    nx, ny = size
    mask = np.zeros((nx, ny), dtype=bool)
    rings = [np.asarray(ring.coords) for ring in boundary_rings(shape)]
    if not rings:
        return mask
    a = np.vstack([r[:-1] for r in rings])
    b = np.vstack([r[1:] for r in rings])
    ys = origin[1] + pixel * np.arange(ny)
    ylo, yhi = np.minimum(a[:, 1], b[:, 1]), np.maximum(a[:, 1], b[:, 1])
    # Vectorised over (edge, row) pairs in chunks of rows; the half-open rule ylo <= y < yhi counts a
    # vertex shared by two edges once.
    rows_per_chunk = max(1, 2_000_000 // max(len(a), 1))
    for r0 in range(0, ny, rows_per_chunk):
        y = ys[r0:r0 + rows_per_chunk]
        hit = (ylo[:, None] <= y[None, :]) & (y[None, :] < yhi[:, None])
        e, r = np.nonzero(hit)
        if e.size == 0:
            continue
        t = (y[r] - a[e, 1]) / (b[e, 1] - a[e, 1])
        x = a[e, 0] + t * (b[e, 0] - a[e, 0])
        order = np.lexsort((x, r))
        r, x = r[order], x[order]
        # crossings come in pairs per row (closed rings); pair k: (2k, 2k+1)
        x0, x1, rr = x[0::2], x[1::2], r[0::2]
        i0 = np.ceil((x0 - origin[0]) / pixel).astype(np.int64)
        i1 = np.floor((x1 - origin[0]) / pixel).astype(np.int64)
        i0 = np.clip(i0, 0, nx)
        i1 = np.clip(i1, -1, nx - 1)
        for lo, hi, row in zip(i0, i1, rr + r0):
            if hi >= lo:
                mask[lo:hi + 1, row] = True
    return mask


def _segments(points, widths, starts):
    """Segment arrays of a set of paths: endpoints, printed widths, path id, flat-start / flat-end flags."""
    n_paths = len(starts) - 1
    inside = np.ones(max(len(points) - 1, 0), dtype=bool)
    inside[starts[1:-1] - 1] = False
    first_vertex = np.arange(len(points) - 1)[inside]
    path_id = np.repeat(np.arange(n_paths), np.diff(starts) - 1)
    p0, p1 = points[first_vertex], points[first_vertex + 1]
    width = printed_segment_width(widths[first_vertex], widths[first_vertex + 1])
    is_first = np.isin(first_vertex, starts[:-1])
    is_last = np.isin(first_vertex + 1, starts[1:] - 1)
    return p0, p1, width, path_id, is_first, is_last


def _split_long(p0, p1, width, path_id, is_first, is_last, max_len):
    """Cut segments longer than max_len into equal collinear pieces (flat-end flags stay at the ends)."""
    length = np.linalg.norm(p1 - p0, axis=1)
    count = np.maximum(np.ceil(length / max_len).astype(np.int64), 1)
    rep = np.repeat(np.arange(len(p0)), count)
    offset = np.arange(len(rep)) - np.repeat(np.cumsum(count) - count, count)
    ta = offset / count[rep]
    tb = (offset + 1) / count[rep]
    q0 = p0[rep] + ta[:, None] * (p1 - p0)[rep]
    q1 = p0[rep] + tb[:, None] * (p1 - p0)[rep]
    first = is_first[rep] & (offset == 0)
    last = is_last[rep] & (offset == count[rep] - 1)
    direction = np.arctan2((p1 - p0)[rep, 1], (p1 - p0)[rep, 0])
    return q0, q1, width[rep], path_id[rep], first, last, direction


def _neighbour_directions(q0, q1, first, last):
    """Unit directions of the previous and next segment of each segment (own direction at path ends)."""
    d = q1 - q0
    n = np.linalg.norm(d, axis=1, keepdims=True)
    d = d / np.where(n > 0, n, 1.0)
    prev = np.vstack([d[:1], d[:-1]])
    nxt = np.vstack([d[1:], d[-1:]])
    prev[first] = d[first]
    nxt[last] = d[last]
    return prev, nxt


def _covers(segments, idx, reach: int, origin, pixel_mm: float, size, round_ends: bool):
    """(segment index, flat pixel index) of every pixel centre that segments ``idx`` cover, each tested in
    the square of pixels ``reach`` either side of its middle (the band definitions: module docstring)."""
    q0, q1, seg_width, d_prev, d_next, first, last = segments
    nx, ny = size
    d = np.arange(-reach, reach + 1)
    di, dj = np.repeat(d, len(d)), np.tile(d, len(d))
    a, b = q0[idx], q1[idx]
    mid = 0.5 * (a + b)
    ci = np.rint((mid[:, 0] - origin[0]) / pixel_mm).astype(np.int64)
    cj = np.rint((mid[:, 1] - origin[1]) / pixel_mm).astype(np.int64)
    pi = ci[:, None] + di[None, :]
    pj = cj[:, None] + dj[None, :]
    px = origin[0] + pi * pixel_mm
    py = origin[1] + pj * pixel_mm
    ab = b - a
    ab2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    t = ((px - a[:, 0:1]) * ab[:, 0:1] + (py - a[:, 1:2]) * ab[:, 1:2]) / ab2[:, None]
    tc = np.clip(t, 0.0, 1.0)
    dx = px - (a[:, 0:1] + tc * ab[:, 0:1])
    dy = py - (a[:, 1:2] + tc * ab[:, 1:2])
    half = 0.5 * seg_width[idx, None]
    hit = dx * dx + dy * dy <= half * half
    # Beyond a segment's ends only the round join's sector counts: the part of the end disk that the
    # neighbouring segment's rectangle does not reach (behind its start / past the previous end).
    # Path ends are flat (first/last) unless round_ends keeps their whole half disc; collinear pieces
    # add nothing.
    beyond_end = t > 1.0
    before_start = t < 0.0
    dn, dp = d_next[idx], d_prev[idx]
    past_next = (px - b[:, 0:1]) * dn[:, 0:1] + (py - b[:, 1:2]) * dn[:, 1:2] > 0.0
    before_prev = (px - a[:, 0:1]) * dp[:, 0:1] + (py - a[:, 1:2]) * dp[:, 1:2] < 0.0
    at_last, at_first = last[idx, None], first[idx, None]
    if round_ends:
        hit &= ~(beyond_end & ~at_last & past_next)
        hit &= ~(before_start & ~at_first & before_prev)
    else:
        hit &= ~(beyond_end & (at_last | past_next))
        hit &= ~(before_start & (at_first | before_prev))
    hit &= (pi >= 0) & (pi < nx) & (pj >= 0) & (pj < ny)
    s_idx, k_idx = np.nonzero(hit)
    return idx[s_idx], (pi[s_idx, k_idx] * ny + pj[s_idx, k_idx]).astype(np.int64)


def paint(points, widths, starts, shape, angle_function, *, pixel_mm: float, margin_mm: float | None = None,
          round_ends: bool = False, progress=None) -> PaintedRaster:
    """Paint paths (ragged: points (N, 2), widths (N,), starts (P + 1,)) on a raster over the shape.

    ``angle_function(x, y)`` gives the target director angle (the field's ``angle``). Path ends are flat
    (the report's definition); ``round_ends`` adds a half disc of the end segment's width beyond each,
    as Vector Slicer's own fill matrix does, to compare with its figures. ``progress(fraction)`` is
    called after each chunk (a 100 mm shape's raster takes 12-15 s).
    """
    points = np.asarray(points, dtype=float)
    widths = np.asarray(widths, dtype=float)
    starts = np.asarray(starts, dtype=np.int64)
    if not (np.isfinite(pixel_mm) and pixel_mm > 0):
        raise ValueError(f"pixel_mm must be > 0, got {pixel_mm!r}")
    w_max = float(widths.max()) if len(widths) else 0.0
    margin = raster_margin_mm(w_max, pixel_mm) if margin_mm is None else margin_mm
    sx, sy, xmax, ymax = shape.bounds
    xmin, ymin = sx, sy
    if len(points):
        xmin, ymin = min(xmin, points[:, 0].min()), min(ymin, points[:, 1].min())
        xmax, ymax = max(xmax, points[:, 0].max()), max(ymax, points[:, 1].max())
    # Pixel centres sit a whole number of pixels plus a golden fraction off the shape's lower bounds:
    # axis-aligned edges (rectangles, seams) and the band edges of lines at simple fractions of the
    # spacing from them (the seeds' lattice) never pass through a row of centres, which would make
    # painted-or-not a rounding question (at half a pixel, a 1e-9 mm shift of the A- fold's paths moved
    # its overlap by 0.3 %).
    origin = tuple(bound - (math.ceil((bound - low + margin) / pixel_mm) - PIXEL_PHASE) * pixel_mm
                   for bound, low in ((sx, xmin), (sy, ymin)))
    pixels = ((xmax + margin - origin[0]) / pixel_mm + 1) * ((ymax + margin - origin[1]) / pixel_mm + 1)
    if not np.isfinite(pixels) or pixels > MAX_PIXELS:
        raise ValueError(raster_too_large(xmax - xmin, ymax - ymin, pixels, pixel_mm, margin))
    nx = int(np.ceil((xmax + margin - origin[0]) / pixel_mm)) + 1
    ny = int(np.ceil((ymax + margin - origin[1]) / pixel_mm)) + 1
    inside = rasterise_polygon(shape, origin, pixel_mm, (nx, ny))
    passes = np.zeros(nx * ny, dtype=np.int32)
    # float32: a pixel sums a few dozen errors of at most pi/2, and the mean over pixels is summed in
    # float64 (raster_metrics); float64 sums were 160 MB of a 100 x 100 mm shape's 0.33 GB raster
    error_sum = np.zeros(nx * ny, dtype=np.float32)
    covers = np.zeros(nx * ny, dtype=np.int32)
    if len(starts) < 2:
        return PaintedRaster(origin=origin, pixel_mm=pixel_mm, inside=inside, passes=passes.reshape(nx, ny),
                             error_sum=error_sum.reshape(nx, ny), covers=covers.reshape(nx, ny))
    max_len = max(w_max, pixel_mm)
    inside_flat = inside.ravel()
    seg = _split_long(*_segments(points, widths, starts), max_len)
    q0, q1, seg_width, pid, first, last, direction = seg
    d_prev, d_next = _neighbour_directions(q0, q1, first, last)
    # Each segment's candidates: the square of pixels within half its length plus half its width of its
    # middle (+ 1 for the rounding of the middle to a pixel), not the longest segment's and widest
    # width's: variable-width streamlines have a vertex every quarter spacing and widths to 1.4 x, and
    # one stencil for all made their raster 3-5 x slower than constant width's (a 100 mm disk's: 41 s).
    reach = np.ceil((0.5 * np.linalg.norm(q1 - q0, axis=1) + 0.5 * seg_width) / pixel_mm).astype(np.int64) + 1
    cost = np.cumsum((2 * reach + 1) ** 2)
    # Chunks of about _CHUNK_COVERS candidates, cut inside paths too (a 40 x 40 mm serpentine is one path
    # of 80 000 segments: whole, its chunk took 3.4 GB). A chunk that continues a path paints the path's
    # previous segment as well, only to tell whether a pass continues across the cut; that segment's
    # covers are counted in its own chunk.
    bounds = [0]
    while bounds[-1] < len(q0):
        done = int(cost[bounds[-1] - 1]) if bounds[-1] > 0 else 0
        bounds.append(max(bounds[-1] + 1, int(np.searchsorted(cost, done + _CHUNK_COVERS, side="right"))))
    bounds[-1] = min(bounds[-1], len(q0))
    segments = (q0, q1, seg_width, d_prev, d_next, first, last)
    for c0, c1 in zip(bounds[:-1], bounds[1:]):
        lo = c0 - 1 if c0 > 0 and pid[c0 - 1] == pid[c0] else c0
        chunk = np.arange(lo, c1)
        parts = [_covers(segments, chunk[reach[chunk] == r], int(r), origin, pixel_mm, (nx, ny), round_ends)
                 for r in np.unique(reach[chunk])]
        sg = np.concatenate([part[0] for part in parts])
        pix = np.concatenate([part[1] for part in parts])
        order = np.lexsort((sg, pix))
        pix, sg = pix[order], sg[order]
        new_pass = np.ones(len(pix), dtype=bool)
        new_pass[1:] = ~((pix[1:] == pix[:-1]) & (pid[sg[1:]] == pid[sg[:-1]]) & (sg[1:] == sg[:-1] + 1))
        # sub-segments of one segment are consecutive indices, so they never start a new pass among themselves
        if lo < c0:  # the previous chunk's last segment: counted there
            own = sg >= c0
            pix, sg, new_pass = pix[own], sg[own], new_pass[own]
        if len(pix) == 0:
            continue
        # Counts per distinct pixel of the chunk (pix is sorted), added at those pixels only: a bincount
        # over the whole raster per chunk cost most of the time on large shapes (20 M pixels x 200 chunks).
        first_of_pixel = np.ones(len(pix), dtype=bool)
        first_of_pixel[1:] = pix[1:] != pix[:-1]
        run = np.cumsum(first_of_pixel) - 1
        chunk_pix = pix[first_of_pixel]
        passes[chunk_pix] += np.bincount(run[new_pass], minlength=len(chunk_pix)).astype(np.int32)
        covers[chunk_pix] += np.bincount(run, minlength=len(chunk_pix)).astype(np.int32)
        in_shape = inside_flat[pix]
        if in_shape.any():
            upix, inv = np.unique(pix[in_shape], return_inverse=True)
            ux = origin[0] + (upix // ny) * pixel_mm
            uy = origin[1] + (upix % ny) * pixel_mm
            psi = np.asarray(angle_function(ux, uy), dtype=float)
            diff = np.mod(direction[sg[in_shape]] - psi[inv] + 0.5 * np.pi, np.pi) - 0.5 * np.pi
            err = np.abs(diff)
            err = np.where(np.isfinite(err), err, 0.0)
            error_sum[upix] += np.bincount(inv, weights=err, minlength=len(upix))
        if progress is not None:
            progress(c1 / len(q0))
    return PaintedRaster(origin=origin, pixel_mm=pixel_mm, inside=inside, passes=passes.reshape(nx, ny),
                         error_sum=error_sum.reshape(nx, ny), covers=covers.reshape(nx, ny))


METRIC_CHUNK_PIXELS = 1 << 20  # raster_metrics sums over chunks: its temporaries stay ~10 MB


def raster_metrics(raster: PaintedRaster) -> dict:
    """coverage, overlap, spill, angle_error_deg of a painted raster (definitions in the module docstring).

    Summed over chunks of the flat raster: whole-raster temporaries (a boolean mask, the per-pixel
    errors) were 0.5 GB on a 100 x 100 mm shape, on top of the raster itself."""
    passes, inside = raster.passes.ravel(), raster.inside.ravel()
    error_sum, covers = raster.error_sum.ravel(), raster.covers.ravel()
    n_inside = n_painted = n_painted_in = 0
    total_passes = 0
    error_total = 0.0
    for c in range(0, len(passes), METRIC_CHUNK_PIXELS):
        p, i = passes[c:c + METRIC_CHUNK_PIXELS], inside[c:c + METRIC_CHUNK_PIXELS]
        painted = p > 0
        painted_in = painted & i
        n_inside += int(i.sum())
        n_painted += int(painted.sum())
        n_painted_in += int(painted_in.sum())
        total_passes += int(p.sum(dtype=np.int64))
        e = error_sum[c:c + METRIC_CHUNK_PIXELS][painted_in]
        error_total += float((e / np.maximum(covers[c:c + METRIC_CHUNK_PIXELS][painted_in], 1)).sum())
    coverage = n_painted_in / n_inside if n_inside else 0.0
    # sum over painted pixels of (passes - 1): unpainted pixels have 0 passes
    overlap = (total_passes - n_painted) / n_painted if n_painted else 0.0
    spill = (n_painted - n_painted_in) / n_painted if n_painted else 0.0
    error = float(np.degrees(error_total / n_painted_in)) if n_painted_in else 0.0
    return {"coverage": coverage, "overlap": overlap, "spill": spill, "angle_error_deg": error}


MAX_FLOOR_SAMPLES = 1.0e6  # director samples for the error floor (x3 angle evaluations): ~0.7 s, 0.2 GB


def director_error_floor(shape, angle_function, *, line_width_mm: float, sample_mm: float | None = None) -> float:
    """The director error (deg) that paths following the director *exactly* still score with this metric.

    A band of width w painted along the director at a point sees, across its width, directors that turn
    at the rate g = |d psi / d n| (n: the in-plane normal to the director; splay and bend both count). A
    straight segment's best angle is the director at its centre line, so the mean error over the band's
    cross-section is at least g w / 4 (the mean of |g delta| for delta uniform in [-w/2, w/2]). It is
    capped at pi/4, the mean of a uniformly random headless angle, where the band spans more than a
    quarter turn (a defect core). Averaged over the shape this is the error an ideal print scores: no
    slicer can beat it by following the director more closely (only by leaving the high-g parts
    unpainted, which costs coverage). Closed forms for tests and the README: d / (4 w) rad on the
    w-wide arc strip (S22), about d / (2 R) on a radial disk of radius R, 0 on the azimuthal disk.

    g is the smaller of the two one-sided differences of the headless angle across the director (one
    side only next to the boundary, where a fold's angle function may be undefined outside its regions),
    sampled at the centres of square cells of ``sample_mm`` (default w / 3) inside the shape. Taking the
    smaller one leaves out jumps of the director (a fold's seam): the floor is that of the smooth turning;
    a band straddling a jump scores more. 0 when no sample falls inside the shape (thinner than a cell).
    """
    if not (np.isfinite(line_width_mm) and line_width_mm > 0):
        raise ValueError(f"line_width_mm must be > 0, got {line_width_mm!r}")
    xmin, ymin, xmax, ymax = shape.bounds
    h = line_width_mm / 3.0 if sample_mm is None else float(sample_mm)
    h = max(h, float(np.sqrt((xmax - xmin) * (ymax - ymin) / MAX_FLOOR_SAMPLES)))
    # Samples start a golden fraction of a cell inside the bounds, not half a cell: with half a cell a
    # row lands exactly on a seam in the middle of a symmetric fold (S-: the director turns infinitely
    # fast there), and the cap turns that one row into a sizable bias.
    offset = 0.5 * (np.sqrt(5.0) - 1.0) * h
    origin = (xmin + offset, ymin + offset)
    size = (max(int(np.ceil((xmax - xmin - offset) / h)), 1), max(int(np.ceil((ymax - ymin - offset) / h)), 1))
    inside = rasterise_polygon(shape, origin, h, size)
    i, j = np.nonzero(inside)
    if i.size == 0:
        return 0.0
    x = origin[0] + i * h
    y = origin[1] + j * h
    psi = np.asarray(angle_function(x, y), dtype=float)
    nx, ny = -np.sin(psi), np.cos(psi)
    eps = 1e-3 * line_width_mm  # the angle functions are smooth: round-off ~1e-13 rad / eps is harmless

    xp, yp, xm, ym = x + eps * nx, y + eps * ny, x - eps * nx, y - eps * ny
    with np.errstate(invalid="ignore"):
        plus = np.asarray(angle_function(xp, yp), dtype=float)
        minus = np.asarray(angle_function(xm, ym), dtype=float)
    # Outside the shape an angle function may be undefined (a fold's regions) or clamped (the arc strip's
    # arccos argument), so a probe outside is not used: one-sided differences next to the boundary.
    ok_p = np.isfinite(plus) & shapely.contains_xy(shape, xp, yp)
    ok_m = np.isfinite(minus) & shapely.contains_xy(shape, xm, ym)
    # The smaller of the two one-sided rates: equal (to O(eps)) where the field is smooth, and a jump
    # (a fold's seam, where a sample may sit on the seam itself) shows on one side only.
    # headless turn between samples: the line-angle difference wrapped to (-pi/2, pi/2]
    forward = np.where(ok_p, np.abs(wrap_line_angle(plus - psi)) / eps, np.inf)
    backward = np.where(ok_m, np.abs(wrap_line_angle(psi - minus)) / eps, np.inf)
    rate = np.minimum(forward, backward)
    rate = np.where(np.isfinite(rate), rate, 0.0)
    per_point = np.minimum(0.25 * line_width_mm * rate, 0.25 * np.pi)
    defined = np.isfinite(psi)  # a grid pattern may leave a sample undefined: it does not count
    return float(np.degrees(per_point[defined].mean())) if defined.any() else 0.0
