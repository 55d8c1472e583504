"""Variable-width paths for a radial director field: straight rays from the +1 defect, their number
doubling at fixed radii.

Why not the streamlines of ``fill``: with variable width, the two neighbours of a line that starts
between them must each give up half their width at once. Greedy seeding starts such lines at staggered
radii, so a line between two starts is narrowed on one side only; a bead cannot be off-centre on its
path, so the line either overlaps the new one or moves sideways, off the director
(``spacing.recentre``). The 5 mm radial disk printed 99.52 % / 2.93 % / 1.37 deg (coverage / overlap /
error) that way. In a fan whose new rays all start at one radius per level, every ray narrows on both
sides at once: nothing moves sideways, and the bands tile the shape apart from the width steps.

Geometry, for a centre c and N rays at angles 2 pi (j + phase) / N (j = 0 .. N - 1):

* level k holds the n_k = N / 2^k rays with 2^k dividing j, down to the core level, whose rays start
  at c (n_k odd, or 2);
* where level k is the finest present, rays are 2 pi / n_k apart, and the band of width
  W = 2 r tan(pi / n_k) (``band_width``) reaches the bisectors of the gaps on both sides: the bands
  tile the plane;
* the rays new at level k start where the coarser level's bands reach twice the narrowest width w_lo,
  r_k = w_lo / tan(pi / n_{k+1}) (``Fan.start_radii``): they start at w_lo, and their neighbours step
  down from 2 w_lo to w_lo there (over ``WIDTH_STEP_MM``, centred on r_k).

N is chosen (``plan_fan``) to minimise the metric's error floor (``quality.director_error_floor``):
a band of width W whose director turns at 1 / r across it scores W / (4 r) = tan(pi / n_k) / 2 on
level k, so the floor is the area-weighted sum of that over the levels. Allowed are the N whose widest
band in the shape is at most the widest width, whose core has at most ``FAN_MAX_CORE_RAYS`` rays, and
whose new rays rarely need an early start to reach min_path before the edge (``ray_starts``). On a disk
of radius R centred on c the floor is (w_lo / 4R)(1 + 2x^2) / x for a top level that starts at x R:
least, 0.97 deg at 0.12 mm and R = 5 mm, for x = 1 / sqrt 2.

A ray runs along the line from the centre, so the fan is used only where the field is radial to within
a small mean deviation (``radial_centre``: to round-off when analytic, to its interpolation when loaded
from pixels), and only at variable width: at constant width the spacing within a level varies by 2 x,
which one width cannot follow.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..director import boundary_rings, wrap_line_angle
from .fill import polyline_length
from .grid import FieldGrid

# The most rays that meet at the centre: the core's rays overlap each other within
# w_lo / (2 tan(pi / m)) of it (35 um for 3 rays at 0.12 mm, 0.125 mm for 7).
FAN_MAX_CORE_RAYS = 7
# rad: the largest mean, over the inside cells, of the angle between the director and the line from the
# fitted centre that still counts as radial. The fan's rays run along those lines, so their mean
# director error exceeds what they would score on an exactly radial field by about this mean. An
# analytic field deviates by round-off (1e-15); a radial disk loaded from pixels by the interpolation
# between them (r = 5 mm, centred or not: 0.0002-0.0008 deg at 0.05 mm pixels, 0.014 at 0.1 mm, 0.05-0.06
# at 0.2 mm; 0.22-0.34 at 0.5 mm, kept as streamlines). At 0.1 mm pixels its streamlines printed
# 99.32 / 3.09 / 1.41 (coverage % / overlap % / error deg), its fan 99.78 / 0.26 / 0.96, the analytic
# disk's fan 99.83 / 0.28 / 0.96. Turned away: a spiral 0.01 rad off radial (0.57 deg), a 0.4 mm square
# of the disk's director turned 90 deg (0.35 deg).
RADIAL_TOLERANCE_RAD = math.radians(0.1)
# ... and the largest angle at any cell farther than RADIAL_CORE_CELLS cells (2 spacings) from the centre:
# the mean alone let a 1.5 mm square turned 90 deg through on a disk of radius 40 mm (review), whose
# rays would cross it 90 deg off. A pixel pattern's interpolation deviates most near the centre, where
# the pixels around it disagree (a 5 mm disk at 0.1 mm pixels: 5.2 deg within a pixel of it, 0.68 deg
# beyond three, 0.54 deg beyond ten; at 0.2 mm pixels 1.13 deg beyond two, 8.5 within one)
RADIAL_MAX_TOLERANCE_RAD = math.radians(3.0)
RADIAL_CORE_CELLS = 8
RADIAL_SAMPLE_CELLS = 4096  # cells ``radial_centre`` fits and tests first
# the sample's test allows this x the tolerance: its mean of a deviation concentrated at a few cells (at
# the centre of a pixel pattern, where pixels disagree most) is that much less exact
RADIAL_SAMPLE_SLACK = 3.0
# mm: where new rays start, their neighbours' width steps down over this length, centred on the start
# (a jump cannot be drawn: the step's segment prints the mean of its two widths). Its hole and overlap
# are two rectangles of WIDTH_STEP_MM / 2 x w_lo / 4 per neighbour; 10 um is ten times the shortest step
# a path keeps.
WIDTH_STEP_MM = 0.01
# x line width: the most a ray's width changes from one vertex to the next (``_vertex_radii``). E per
# segment prints the mean width, so the taper is drawn in steps of at most 2 um at 0.2 mm lines.
FAN_WIDTH_CHANGE_RATIO = 0.01
# x spacing: the longest segment of a ray. Its width is linear in r between the steps, which the
# segments follow to FAN_WIDTH_CHANGE_RATIO, so no finer spacing is needed (the streamlines' variable
# widths take a vertex every quarter spacing, where they follow measured free space); at a quarter
# spacing the 100 mm radial square's fan had 2.9 M vertices and its raster 1.36 GB.
FAN_VERTEX_SPACING_RATIO = 1.0
# mm: the shortest segment ``_vertex_radii`` makes, twice the shortest step a path keeps
# (``slicer.MIN_STEP_MM``), where a steep taper near the centre asks for finer ones
MIN_SEGMENT_MM = 2e-3
# rad: half gaps are capped just under a right angle, where the bands' reach r tan(half gap) diverges
# (a ray with no started neighbour within half the fan: its width is then the widest)
MAX_HALF_GAP = 0.5 * math.pi - 1e-9
# Fraction of the shape's area: how much early-started ray (length x narrowest width) a fan may have
# before a fan with fewer early starts is preferred over a lower error floor (``plan_fan``).
FAN_MAX_EARLY_AREA = 0.01
# How near the shape's edge (mm) a point counts as on it (a radial centre, a ray's stretch along an edge):
# far above a fitted centre's round-off (1e-14 mm), far below anything printed
ON_SHAPE_MM = 1e-9


@dataclass(frozen=True)
class Fan:
    """A fan of rays: ``level_counts`` n_0 = N > n_1 > ... (the core last); the rays new at level k
    start at ``start_radii[k]`` from ``centre`` (the core's at 0)."""
    centre: tuple[float, float]
    level_counts: tuple[int, ...]
    start_radii: tuple[float, ...]
    phase: float = 0.0  # ray j lies at angle 2 pi (j + phase) / N on layer 0 (``edge_phase``)

    @property
    def rays(self) -> int:
        return self.level_counts[0]

    def level_of(self, ray: int) -> int:
        """The level at which ray ``ray`` (0 .. N - 1) first appears: the coarsest level holding it."""
        level = 0
        while level + 1 < len(self.level_counts) and ray % (self.rays // self.level_counts[level + 1]) == 0:
            level += 1
        return level

    def level_starts(self) -> np.ndarray:
        """Per ray, the radius its level starts at."""
        return np.array([self.start_radii[self.level_of(j)] for j in range(self.rays)])


def half_band(radius, half_gap):
    """How far (mm) a ray's band must reach sideways at ``radius`` from the centre to meet the bisector
    of a gap of 2 x ``half_gap`` (rad) to the next ray: r tan(half gap)."""
    return np.asarray(radius) * np.tan(np.minimum(half_gap, MAX_HALF_GAP))


def band_width(radius, rays):
    """Width (mm) of a ray's band reaching the bisectors of its gaps, at ``radius`` from the centre of
    ``rays`` evenly spread rays: 2 r tan(pi / n) (``half_band`` on both sides; for n = 2, one line
    through the centre: unbounded)."""
    rays = np.asarray(rays)
    return np.where(rays > 2, 2.0 * half_band(radius, np.pi / rays), np.inf)


def radial_centre(grid: FieldGrid, *, tolerance_rad: float = RADIAL_TOLERANCE_RAD) -> tuple[float, float] | None:
    """The centre c of the field sampled on ``grid`` if the director at the inside cells points along the
    line from c (a radial field, any shape, c inside it or not) to within a mean deviation of
    ``tolerance_rad``, else None.

    c is the least-squares meeting point of the director lines through the cell centres; the test is then
    the mean angle between each director and the direction from c, over the cells farther than a cell
    from c (at c itself the director is a convention), and the largest, over the cells farther than
    ``RADIAL_CORE_CELLS`` (within ``RADIAL_MAX_TOLERANCE_RAD``). Fitted and tested on a sample of the cells first,
    so that a field that is not radial is turned away at a fraction of the cost (0.6 s for the 4 M cells
    of a 100 mm radial square)."""
    i, j = np.nonzero(grid.inside)
    if len(i) < 3:
        return None
    sample = np.linspace(0, len(i) - 1, min(len(i), RADIAL_SAMPLE_CELLS)).astype(np.int64)
    if len(sample) == len(i):
        return _fitted_centre(grid, i, j, tolerance_rad)
    if _fitted_centre(grid, i[sample], j[sample], RADIAL_SAMPLE_SLACK * tolerance_rad) is None:
        return None
    return _fitted_centre(grid, i, j, tolerance_rad)


def _fitted_centre(grid: FieldGrid, i: np.ndarray, j: np.ndarray, tolerance_rad: float):
    """``radial_centre`` on the cells (i, j)."""
    points = np.stack([grid.origin[0] + grid.cell_mm * i, grid.origin[1] + grid.cell_mm * j], axis=1)
    psi = 0.5 * np.arctan2(grid.s2[i, j], grid.c2[i, j])
    normal = np.stack([-np.sin(psi), np.cos(psi)], axis=1)  # c lies on the director line: normal . (c - p) = 0
    # centred on the cells' mean, so that the normal equations do not lose digits to the coordinates
    mean = points.mean(axis=0)
    rel = points - mean
    a = normal.T @ normal
    b = normal.T @ np.einsum("ij,ij->i", normal, rel)
    # directors all (nearly) parallel: no meeting point (a uniform field)
    if np.linalg.cond(a) > 1e12:
        return None
    centre = np.linalg.solve(a, b)
    away = rel - centre
    distance = np.hypot(away[:, 0], away[:, 1])
    tested = distance > grid.cell_mm
    if not tested.any():
        return None
    off = np.abs(wrap_line_angle(psi[tested] - np.arctan2(away[tested, 1], away[tested, 0])))
    if np.mean(off) > tolerance_rad:
        return None
    beyond_core = distance[tested] > RADIAL_CORE_CELLS * grid.cell_mm
    if beyond_core.any() and np.max(off[beyond_core]) > RADIAL_MAX_TOLERANCE_RAD:
        return None
    return (float(centre[0] + mean[0]), float(centre[1] + mean[1]))


def _odd_part(n: int) -> int:
    while n % 2 == 0:
        n //= 2
    return n


def fan_levels(rays: int, narrowest: float) -> tuple[tuple[int, ...], tuple[float, ...]]:
    """(level_counts, start_radii) of a fan of ``rays`` rays (>= 2) at narrowest width ``narrowest``."""
    counts = [rays]
    while counts[-1] % 2 == 0 and counts[-1] > 2:
        counts.append(counts[-1] // 2)
    # the rays new at level k start where level k + 1's bands are 2 x narrowest wide (band_width solved
    # for r); after a core of 2 (one line, unbounded band) at once
    starts = [narrowest / math.tan(math.pi / counts[k + 1]) if counts[k + 1] > 2 else 0.0
              for k in range(len(counts) - 1)]
    return tuple(counts), tuple(starts) + (0.0,)


def _disk_areas(shape, centre, radii) -> dict:
    """Area of ``shape`` within each radius of ``centre`` (inf: the whole shape)."""
    import shapely

    point = shapely.Point(centre)
    return {r: (shape.area if not math.isfinite(r) else 0.0 if r <= 0.0
                else shapely.intersection(shape, point.buffer(r, quad_segs=64)).area) for r in set(radii)}


def fan_error_floor(shape, centre, level_counts, start_radii) -> float:
    """The fan's error floor (rad, area-weighted over ``shape``): tan(pi / n_k) / 2 on the annulus where
    level k is the finest present (a core of 2 rays, one line: pi / 4, the metric's cap)."""
    outer = (math.inf,) + tuple(start_radii[:-1])
    areas = _disk_areas(shape, centre, outer + tuple(start_radii))
    total = 0.0
    for n, lo, hi in zip(level_counts, start_radii, outer):
        floor = 0.5 * math.tan(math.pi / n) if n > 2 else 0.25 * math.pi
        total += floor * (areas[hi] - areas[lo])
    return total / shape.area


def farthest(shape, centre) -> float:
    """The largest distance from ``centre`` to a point of ``shape`` (a polygon's farthest point is a vertex)."""
    import shapely

    return float(np.max(np.hypot(*(shapely.get_coordinates(shape) - np.asarray(centre, dtype=float)).T)))


def plan_fan(shape, centre, *, narrowest: float, widest: float, min_path: float, shortest: float) -> Fan | None:
    """The fan of least error floor (``fan_error_floor``) over ``shape`` whose bands stay within
    [narrowest, widest] (mm), among ray counts whose core has at most ``FAN_MAX_CORE_RAYS`` rays and
    whose rays ``ray_starts`` (with ``shortest``) starts early for min_path over at most
    ``FAN_MAX_EARLY_AREA`` of the shape (length started early x narrowest; if none does, the least such
    area); None if that fan prints no ray (a ring narrower than ``shortest`` round the centre). An early
    start puts a ray where its level's bands are narrower than the narrowest: a 2 mm disk's least-floor
    fan (80 rays, from 1.525 mm) started its 40 outer rays 0.53 mm early and overlapped 7.5 % (48 rays:
    0.4 %)."""
    far = farthest(shape, centre)
    # the top level's widest band, 2 far tan(pi / N), must fit; beyond `high` the top level starts
    # outside the shape (its start radius narrowest / tan(2 pi / N) exceeds `far`)
    low = max(2, math.ceil(math.pi / math.atan(widest / (2.0 * far))))
    high = max(low, math.ceil(2.0 * math.pi / math.atan(narrowest / far)))
    candidates = [n for n in range(low, high + 1) if _odd_part(n) <= FAN_MAX_CORE_RAYS]
    if not candidates:  # the next power of two above `low` always qualifies
        candidates = [2 ** math.ceil(math.log2(low))]
    scored = []
    edges = edge_directions(shape, centre, shortest)  # (none unless the centre is on the edge)
    for n in candidates:
        counts, radii = fan_levels(n, narrowest)
        phase = edge_phase(edges, n)
        fan = Fan(centre=(float(centre[0]), float(centre[1])), level_counts=counts, start_radii=radii, phase=phase)
        pieces = ray_pieces(shape, centre, 2.0 * np.pi * (np.arange(n) + phase) / n, far + 1.0)
        starts = ray_starts(fan, pieces, min_path=min_path, widest=widest, shortest=shortest)
        early = fan.level_starts() - starts
        early_area = float(np.sum(early[np.isfinite(early) & (early > 0.0)])) * narrowest / shape.area
        scored.append((max(early_area, FAN_MAX_EARLY_AREA), fan_error_floor(shape, centre, counts, radii), fan,
                       bool(np.isfinite(starts).any())))
    *_, best, prints = min(scored, key=lambda t: t[:2])
    return best if prints else None


def angle_inside(shape, centre, radius: float) -> float:
    """The angle (rad, 0 to 2 pi) that ``shape`` spans seen from ``centre``, on the circle of ``radius``
    about it: 2 pi inside, pi on a straight edge, pi / 2 at a square's corner."""
    import shapely

    circle = shapely.Point(centre).buffer(radius, quad_segs=256).exterior
    return float(circle.intersection(shape).length / radius)


def edge_phase(edges: np.ndarray, rays: int) -> float:
    """The turn (a fraction of the angle between N = ``rays`` rays) that puts the first of the directions
    ``edges`` (rad: ``edge_directions``, the edges through a centre on the shape's edge) half way between two
    rays; 0 where there are none. A ray along an edge through the centre would print half its band
    outside the shape (a 10 mm square about its corner spilled 2.7 %); half way, the bands beside the edge
    tile up to it, and where the edges through the centre meet at a multiple of the angle between rays (a
    square's corner, a straight edge: N a multiple of 4) the other edge is too."""
    if len(edges) == 0:
        return 0.0
    return float(np.mod(edges[0] * rays / (2.0 * np.pi) + 0.5, 1.0))


def edge_directions(shape, centre, radius: float) -> np.ndarray:
    """The directions (rad, from ``centre``) of the edges through it where it lies on the shape's edge
    (else none): where the circle of ``radius`` about it crosses the edge of the part it lies on. (The
    ends of the circle's pieces inside the shape are not all crossings: the circle's ring starts at
    angle 0, so a piece through angle 0 came back cut there, review.)"""
    import shapely

    point = shapely.Point(centre)
    parts = [g for g in getattr(shape, "geoms", [shape]) if g.boundary.distance(point) < ON_SHAPE_MM]
    if not parts:
        return np.zeros(0)
    crossings = shapely.get_coordinates(point.buffer(radius, quad_segs=256).exterior.intersection(parts[0].boundary))
    return np.arctan2(crossings[:, 1] - centre[1], crossings[:, 0] - centre[0])


def wedge_share(shape, centre, width: float, *, sample_mm: float) -> float:
    """The share of ``shape`` that the flat ends of beads ``width`` wide along rays from ``centre`` leave
    unprinted where the rays cross its edges obliquely: W |cos b| / 8 per unit of edge, b the angle
    between ray and edge (each ray's end leaves a triangle of (W / 2)^2 / (2 tan b) beside it, and rays
    meet the edge sin b / W apart), summed along the edges sampled every ``sample_mm``. Rays across a
    thin strip graze its long edges: 9.7 % estimated for a 23 x 0.7 mm strip whose fan printed 94.1 %."""
    import shapely

    c = np.asarray(centre, dtype=float)
    total = 0.0
    for ring in boundary_rings(shape):
        points = shapely.get_coordinates(shapely.segmentize(ring, sample_mm))
        edge, away = np.diff(points, axis=0), 0.5 * (points[1:] + points[:-1]) - c
        length, reach = np.hypot(*edge.T), np.hypot(*away.T)
        ok = (length > 0.0) & (reach > 0.0)
        cos = np.abs(np.einsum("ij,ij->i", edge[ok], away[ok])) / (length[ok] * reach[ok])
        total += float(np.sum(length[ok] * cos)) * width / 8.0
    return total / shape.area


def ray_pieces(shape, centre, angles: np.ndarray, far: float) -> list[list[tuple[float, float]]]:
    """Per ray from ``centre`` at each of ``angles``, the radii (entry, exit) of its stretches inside
    ``shape`` out to ``far``, outwards."""
    import shapely

    c = np.asarray(centre, dtype=float)
    u = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    rays = shapely.linestrings(np.stack([np.broadcast_to(c, u.shape), c + far * u], axis=1))
    parts, ray = shapely.get_parts(shapely.intersection(rays, shape), return_index=True)
    # LineStrings (a ray touching a vertex gives a Point; one missing the shape, an empty LineString)
    lines = (shapely.get_type_id(parts) == 1) & ~shapely.is_empty(parts)
    parts, ray = parts[lines], ray[lines]
    radii = [np.einsum("ij,ij->i", shapely.get_coordinates(shapely.get_point(parts, k)) - c, u[ray])
             for k in (0, -1)]
    entry, exit_ = np.minimum(*radii), np.maximum(*radii)
    out: list[list[tuple[float, float]]] = [[] for _ in angles]
    # a stretch along an edge through the centre (an offset layer's ray on a square's side) would print
    # half its band outside: left out, its neighbours reach the edge as beside any unstarted ray
    middle = c + (0.5 * (entry + exit_))[:, None] * u[ray]
    along_edge = shapely.distance(shape.boundary, shapely.points(middle)) < ON_SHAPE_MM
    for j, a, b, edge in zip(ray.tolist(), entry.tolist(), exit_.tolist(), along_edge.tolist()):
        if b > a and not edge:
            out[j].append((a, b))
    return [sorted(p) for p in out]


def ray_starts(fan: Fan, pieces, *, min_path: float, widest: float, shortest: float) -> np.ndarray:
    """Per ray, the radius from which it is printed (inf: nowhere): its level's (``Fan.start_radii``),
    except where the stretch of the shape it would start in leaves it shorter than ``min_path`` (a new
    ray near the edge would print a stub). There it is left out of that stretch if its neighbours can
    cover the gap without it (their bands, twice as wide apart, stay within ``widest`` out to the
    stretch's exit: no sideways mismatch, which an earlier start brings), else it starts ``min_path``
    before the exit (not before the ray enters the shape). Then it starts where its first stretch at
    least ``shortest`` long begins (shorter ones are not printed): its neighbours' widths are those of
    the rays printed, ``ray_widths``."""
    starts = fan.level_starts()
    for j, stretches in enumerate(pieces):
        level = fan.level_of(j)
        for entry, exit_ in stretches:
            if not (entry < starts[j] < exit_ and exit_ - starts[j] < min_path):
                continue
            if band_width(exit_, fan.level_counts[level] // 2) <= widest:
                later = [e for e, _ in stretches if e > exit_]
                starts[j] = min(later) if later else np.inf
            else:
                starts[j] = max(entry, exit_ - min_path)
        starts[j] = next((max(entry, starts[j]) for entry, exit_ in stretches
                          if exit_ - max(entry, starts[j]) >= shortest), np.inf)
    return starts


def nearest_started(starts: np.ndarray, ray: int) -> tuple[np.ndarray, np.ndarray]:
    """For ray ``ray``, on either side (the rays ray - 1, ray - 2, ... and ray + 1, ray + 2, ..., at most
    half the fan), the running minimum of their start radii: entry d - 1 is the radius beyond which a
    ray within d places on that side has started."""
    n = len(starts)
    d = np.arange(1, n // 2 + 1)
    return tuple(np.minimum.accumulate(starts[(ray + side * d) % n]) for side in (-1, 1))


def ray_widths(radii: np.ndarray, reaches, rays: int, *, narrowest: float, widest: float) -> np.ndarray:
    """Widths (mm) of a ray's vertices at ``radii``: its band reaches the bisectors to the nearest
    started ray on either side (``band_sides``; ``band_width`` where both gaps are equal), clamped to
    [narrowest, widest]."""
    near_minus, near_plus = band_sides(radii, reaches, rays)
    return np.clip(near_minus + near_plus, narrowest, widest)


EDGE_SEARCH_MM = 1.0  # how far past a shifted ray's end its edge is looked for (shifts are a fraction of that)
# The most a ray's shift towards the middle of its band may change per mm of radius (tan 5 deg): where a
# neighbour starts, the shift moves over a ramp instead of a kink
BAND_SHIFT_SLOPE = math.tan(math.radians(5.0))


def band_sides(radii, reaches, rays: int) -> tuple[np.ndarray, np.ndarray]:
    """A ray's own band at ``radii``: how far it reaches on either side (towards the previous ray, towards
    the next), to the bisector with the nearest started ray there (``half_band`` of ``nearest_started``'s
    ``reaches``); ``ray_widths`` is their sum, clamped."""
    radii = np.asarray(radii, dtype=float)
    # first d whose running minimum is <= r: the nearest started ray is d places away
    return tuple(half_band(radii, np.pi * (np.searchsorted(-reach, -radii, side="left") + 1) / rays)
                 for reach in reaches)


def band_centre_shifts(radii, near_minus, near_plus, width) -> np.ndarray:
    """Sideways shifts (mm, towards the next ray) that put a ray's printed band of ``width`` in the middle
    of its own band, which reaches ``near_minus`` and ``near_plus`` to either side (``band_sides``, each
    at most as far as the shape's edge). The two differ where a neighbour on one side is left out or
    started early near the edge (``ray_starts``): printed on the ray, the band overlapped the near
    neighbour's and left a slit beside the far one (a radial field about (3, 2) in a 10 x 6 mm rectangle,
    variable width: four such stripe pairs). Within a stretch of fixed neighbours the shift grows with
    the radius, a turn of the ray about the centre: it stays on the director. Where the band is wider
    than the line, the line keeps to the nearer side's bisector (the hole goes to the far side). Changes
    are spread over ramps of at most ``BAND_SHIFT_SLOPE``."""
    radii = np.asarray(radii, dtype=float)
    shift = 0.5 * (near_plus - near_minus)
    room = np.maximum(0.5 * np.asarray(width) - np.minimum(near_minus, near_plus), 0.0)
    shift = np.clip(shift, -room, room)
    # slope-limited forwards and backwards; their mean ramps across each change, centred on it
    dr = np.diff(radii)
    forward, backward = shift.copy(), shift.copy()
    for i in range(1, len(shift)):
        limit = BAND_SHIFT_SLOPE * dr[i - 1]
        forward[i] = np.clip(shift[i], forward[i - 1] - limit, forward[i - 1] + limit)
    for i in range(len(shift) - 2, -1, -1):
        limit = BAND_SHIFT_SLOPE * dr[i]
        backward[i] = np.clip(shift[i], backward[i + 1] - limit, backward[i + 1] + limit)
    return 0.5 * (forward + backward)


def _lasting(mask: np.ndarray, radii: np.ndarray, length: float) -> np.ndarray:
    """``mask`` without its runs of vertices spanning less than ``length`` of radius: a ray whose
    neighbour enters the shape a micrometre later than it (a hole's polygon between its vertices) is
    uneven at its first vertex only, which is no reason to shift it (an annulus's rays, shifted there and
    ramped back, left stripe pairs round the hole: 99.81 -> 98.93 % coverage)."""
    out = mask.copy()
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    for start, stop in zip(edges[0::2], edges[1::2]):
        if radii[stop - 1] - radii[start] < length:
            out[start:stop] = False
    return out


def _to_the_edge(points: np.ndarray, normal: np.ndarray, near_minus, near_plus, shape):
    """``near_minus`` and ``near_plus`` each cut to the shape's edge where the band on that side would
    cross it (the distance along the normal to the first crossing; a ray beside an edge through the centre
    has no neighbour on the edge's side, only the edge)."""
    import shapely

    at = shapely.points(points)
    out = []
    for near, sign in ((near_minus, -1.0), (near_plus, 1.0)):
        # (a side with no started ray within half the fan reaches r tan(MAX_HALF_GAP): 1 m passes any edge)
        far = points + sign * np.minimum(near, 1e3)[:, None] * normal
        crossings = shapely.intersection(shapely.linestrings(np.stack([points, far], axis=1)), shape.boundary)
        to_edge = np.where(shapely.is_empty(crossings), np.inf, shapely.distance(at, crossings))
        out.append(np.minimum(near, to_edge))
    return tuple(out)


def _last_end_on_the_edge(points: np.ndarray, widths: np.ndarray, shape) -> tuple[np.ndarray, np.ndarray]:
    """``points`` and their ``widths`` with the last end on the shape's edge: a shifted ray meets the edge a
    little before or after the unshifted one did, so vertices past the edge are cut off at it, and an end
    short of it is moved on along its segment to it. (The first end is not shifted: ``fan_lines``.)"""
    import shapely

    if len(points) < 2:
        return points, widths
    inside = shapely.contains_xy(shape, points[:, 0], points[:, 1]) | (
        shapely.distance(shape.boundary, shapely.points(points)) <= ON_SHAPE_MM)
    if inside.all():  # short of the edge: on along the last segment
        p, q = points[-2], points[-1]
        ahead = q + EDGE_SEARCH_MM * (q - p) / max(float(np.hypot(*(q - p))), 1e-12)
        hit = shapely.intersection(shapely.linestrings([p, ahead]), shape.boundary)
        if not hit.is_empty:
            found = shapely.get_coordinates(hit)
            points = points.copy()
            points[-1] = found[np.argmin(np.hypot(*(found - q).T))]
        return points, widths
    k = int(np.flatnonzero(inside)[-1]) if inside.any() else -1
    if k < 0 or k == len(points) - 1:
        return points, widths
    hit = shapely.intersection(shapely.linestrings([points[k], points[k + 1]]), shape.boundary)
    if hit.is_empty:
        return points, widths
    found = shapely.get_coordinates(hit)
    crossing = found[np.argmin(np.hypot(*(found - points[k]).T))]
    return np.vstack([points[:k + 1], crossing]), np.append(widths[:k + 1], widths[k + 1])


def _width_steps(reaches) -> np.ndarray:
    """The radii at which a ray's nearest started neighbour on either side changes (``nearest_started``)."""
    return np.unique(np.concatenate([np.unique(reach) for reach in reaches]))


def fan_lines(fan: Fan, shape, *, phase: float, narrowest: float, widest: float, step: float, min_path: float,
              shortest: float, max_width_change: float, printed: tuple[float, float] | None = None
              ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The fan's rays clipped to ``shape`` (one line per stretch inside it, from the centre outwards,
    starting at ``ray_starts``), vertices at most ``step`` apart and ``max_width_change`` in width
    (``_vertex_radii``), and their widths per vertex (``ray_widths``). Ray j lies at angle
    2 pi (j + fan.phase + phase) / N. ``printed``: the range the widths will be clipped to for printing
    (default [narrowest, widest]), within which the vertices follow them. Stretches shorter than
    ``shortest`` (the line width; a ray grazing a corner) are left out: a bead shorter than it is wide is
    a blob."""
    import shapely

    centre = np.asarray(fan.centre, dtype=float)
    low, high = (narrowest, widest) if printed is None else printed
    angles = 2.0 * np.pi * (np.arange(fan.rays) + fan.phase + phase) / fan.rays
    pieces = ray_pieces(shape, centre, angles, farthest(shape, centre) + 1.0)
    starts = ray_starts(fan, pieces, min_path=min_path, widest=widest, shortest=shortest)
    lines, widths = [], []
    for j, (angle, stretches) in enumerate(zip(angles, pieces)):
        u = np.array([math.cos(angle), math.sin(angle)])
        reaches = None
        for entry, exit_ in stretches:
            a = max(entry, starts[j])
            if exit_ - a < shortest:
                continue
            if reaches is None:
                reaches = nearest_started(starts, j)

            def taper(r, reaches=reaches):  # the width before its clamp: linear in r between steps
                return ray_widths(r, reaches, fan.rays, narrowest=0.0, widest=np.inf)

            radii = _vertex_radii(a, exit_, step, _width_steps(reaches), taper, max_width_change,
                                  clamp=(max(narrowest, low), min(widest, high)))
            near_minus, near_plus = band_sides(radii, reaches, fan.rays)
            width = np.clip(near_minus + near_plus, narrowest, widest)  # (ray_widths)
            points = centre + radii[:, None] * u
            uneven = near_minus != near_plus
            if uneven.any():
                # not at a vertex on the edge (where a ray enters the shape): there the edge cuts one side
                # to 0 and misses the other as rounding falls, and the ramp carried that half-width shift
                # 0.5 mm into the ray (review: a U-shape about a centre in its notch, 99.52 -> 99.40 %)
                at = np.flatnonzero(uneven)
                uneven[at] = shapely.distance(shape.boundary, shapely.points(points[at])) > ON_SHAPE_MM
            uneven = _lasting(uneven, radii, shortest)
            if uneven.any():
                normal = np.array([-u[1], u[0]])  # towards the next ray (angle increasing)
                # even where the unevenness does not last (no shift there), cut to the edge where it does
                mean = 0.5 * (near_minus + near_plus)
                near_minus, near_plus = np.where(uneven, near_minus, mean), np.where(uneven, near_plus, mean)
                near_minus[uneven], near_plus[uneven] = _to_the_edge(points[uneven], normal, near_minus[uneven],
                                                                     near_plus[uneven], shape)
                # from no shift at the ray's start: a ray from the centre stays on it (review: rays from a
                # centre on the edge crossed there), and one entering across an edge starts on it
                ramp = BAND_SHIFT_SLOPE * (radii - a)
                shift = np.clip(band_centre_shifts(radii, near_minus, near_plus, width), -ramp, ramp)
                moved, moved_width = _last_end_on_the_edge(points + shift[:, None] * normal, width, shape)
                # (not where that cuts a ray min_path long, started so near the edge, under min_path)
                if polyline_length(moved) >= min(min_path, exit_ - a) - 1e-9:
                    points, width = moved, moved_width
            lines.append(points)
            widths.append(width)
    return lines, widths


def _vertex_radii(a: float, b: float, step: float, steps_at, taper, max_change: float,
                  clamp: tuple[float, float] = (-np.inf, np.inf)) -> np.ndarray:
    """Radii of a ray piece's vertices from ``a`` to ``b``: a pair about ``WIDTH_STEP_MM`` apart round
    each radius in ``steps_at`` inside the piece (where its width steps; steps nearer than two step
    lengths share one pair), and between the pairs evenly spaced vertices at most ``step`` apart and
    close enough that ``taper`` (radii -> unclamped widths, linear in r between steps) changes by at
    most ``max_change`` from one to the next (unless that needs segments under ``MIN_SEGMENT_MM``); the
    clamped widths change by no more. Where the taper lies beyond ``clamp`` all along a stretch, the
    printed width is constant there and only ``step`` counts (a ray beside the open side of a centre on
    the edge, whose taper diverges, took a vertex every 2 um along 20 mm).
    A printer meters one width per segment: the band between two vertices is as wide as their mean, not
    the taper the rays' widths follow (with 0.05 mm segments the radial disk's read-back coverage fell
    0.4 % under what a raster painting the taper gave; the quality raster now paints the mean too)."""
    half = 0.5 * WIDTH_STEP_MM
    pairs: list[list[float]] = []
    for r in sorted(r for r in steps_at if a + 2.0 * WIDTH_STEP_MM < r < b - 2.0 * WIDTH_STEP_MM):
        if pairs and r - pairs[-1][1] < 2.0 * WIDTH_STEP_MM:
            pairs[-1][1] = r + half  # both neighbours' rays starting at about one radius: one step
        else:
            pairs.append([r - half, r + half])
    bounds = [a] + [x for pair in pairs for x in pair] + [b]
    # stretches between the steps: (a, p1 start), (p1 end, p2 start), ..., (pk end, b), each evenly
    # divided; the segment from one stretch's end to the next one's start is a step
    out = []
    for lo, hi in zip(bounds[0::2], bounds[1::2]):
        ends = taper(np.array([lo, hi]))
        change = abs(float(ends[1] - ends[0]))
        if (ends <= clamp[0]).all() or (ends >= clamp[1]).all():
            change = 0.0  # beyond the clamp all along (the taper is linear): one printed width
        n = max(1, math.ceil((hi - lo) / step), math.ceil(change / max_change))
        n = min(n, max(1, int((hi - lo) / MIN_SEGMENT_MM)))
        out.append(np.linspace(lo, hi, n + 1))
    return np.concatenate(out)
