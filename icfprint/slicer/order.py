"""Joining and ordering paths: printed links where the director allows, then travel-minimising order.

* Splices (before widths are set): two line ends that face each other nearly in line become one line
  (``splice_facing_ends``).
* Links: two path ends closer than ``link_max_mm`` are joined by a straight printed segment if the
  link stays inside the shape (and does not run along its edge for more than ``edge_run_max_mm``), keeps
  clear of other lines (and of the joined ones away from the joined ends), turns by at most 90 deg from
  each path's end direction, and its mean angle to the director (sampled along it) is below
  ``link_max_error_deg``. Candidate links are taken greedily, cheapest (shortest x (1 + error)) first;
  a union-find keeps chains acyclic.
* Order: greedy nearest end (either end of a chain may start it), then 2-opt with orientation
  (reversing a stretch of the tour reverses its chains; only the two boundary travel moves change).
"""
from __future__ import annotations

import copy

import numpy as np
from scipy.spatial import cKDTree

from . import kernels
from .fill import arc_lengths, cut_by_arc, line_owner
from .grid import FieldGrid

# Splicing facing ends (``splice_facing_ends``). Two lines that end face to face, nearly in line, are one
# line cut in two by the termination test: a line traced towards another's end stops a termination
# distance short of it (radial disk, variable width: 104 such pairs, 0.8 of its 1.2 % holes within
# 0.15 mm of a line end).
SPLICE_REACH_RATIO = 1.5  # x spacing: farthest apart two facing ends may be
SPLICE_LATERAL_RATIO = 0.6  # x spacing: largest sideways offset between them (a neighbour sits at 1)
SPLICE_BEHIND_RATIO = 0.5  # x spacing: how far the ends may already overlap along the lines
SPLICE_FACING_DEG = 30.0  # the two ends' directions are opposite within this angle
# The ends are trimmed back (at most SPLICE_TRIM_RATIO x spacing each) so that the joining segment makes
# this angle with two parallel lines. The director error a join adds is about its sideways
# offset x width whatever its length, so the angle only spreads it; 5 and 12 deg scored within 0.05 %.
SPLICE_TURN_DEG = 8.0
SPLICE_TRIM_RATIO = 1.0
# The trim is worked out for parallel lines; curved lines turn a little over a spacing, lines at an angle
# more: a join turning more than SPLICE_TURN_DEG + this from either end is refused (a review found a
# 69.5 deg zig-zag where two crossing lines' ends overlapped near a hole's apex).
SPLICE_TURN_SLACK_DEG = 4.0

# x spacing: the longest stretch of a link that may run with its centre within a quarter width of the
# boundary (a U-turn link at an edge is about one spacing; a link along a hole's edge is not)
EDGE_RUN_RATIO = 2.0

# U-turns (``link_paths`` with ``u_turn_spacing``, the scene's ``[slice] serpentine``): two neighbouring
# lines that leave through the same edge (outward headings within U_TURN_PARALLEL_DEG) are joined by a
# straight link along it, centre line on the edge, so that a strip prints as one serpentine. The link
# runs across the director (it cannot follow it), so it is an option (what it costs: the results file,
# twelfth pass).
U_TURN_PARALLEL_DEG = 30.0
# x spacing: the longest U-turn, about the longest run a link may have along an edge, so that a U-turn on
# a hole's edge puts little more into the hole than any link may. Neighbours that meet an edge at 30 deg
# end 2 spacings apart along it; a tenth of slack for the scatter of variable-width ends (a 20 x 3 mm
# strip at 30 deg printed as 20 serpentines with variable width, 1 at constant width: a review helper).
# Neighbours at under 27 deg (1 / sin = 2.2) are not joined.
U_TURN_MAX_RATIO = 1.1 * EDGE_RUN_RATIO
U_TURN_MIN_RATIO = 0.5  # x spacing: ends closer than this are one line's, not two neighbours'
# Each end must leave through the edge, its heading at least this far from running along it or into the
# shape (a line that only passed 0.14 mm under an edge, heading into the shape, was joined to one on the
# next side and the link ran back over its own last 0.65 mm), and the link must turn at least this much
# from each heading (it may not run back along a line)
U_TURN_MIN_ANGLE_DEG = 20.0
# x spacing: a line's last step this short is dropped before its U-turn (a variable-width line ended with
# a 1.2 um step along the edge, and the turn went back over it: the path touched itself)
U_TURN_SHORT_STEP_RATIO = 0.05


def _end_heading(line: np.ndarray, at_end: bool) -> np.ndarray:
    """Unit direction in which the path leaves through that end (outwards)."""
    if at_end:
        v = line[-1] - line[max(len(line) - 3, 0)]
    else:
        v = line[0] - line[min(2, len(line) - 1)]
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def _end_headings(lines: list[np.ndarray]) -> np.ndarray:
    """(2n, 2): the outward heading of every end, end 2k the start of line k and 2k + 1 its end."""
    return np.array([_end_heading(lines[e // 2], e % 2 == 1) for e in range(2 * len(lines))])


class _Vertices:
    """All lines' vertices binned in cells (``kernels.PointCells``, of about the clearance the links keep),
    with each vertex's line and arc length from its line's start."""

    def __init__(self, lines: list[np.ndarray], cell: float):
        self.cells = kernels.PointCells(np.vstack(lines), cell)
        self.owner = line_owner(lines)
        self.arcs = [arc_lengths(l) for l in lines]
        self.arc = np.concatenate(self.arcs)
        self.total = np.array([a[-1] for a in self.arcs])


class _Segments:
    """The straight pieces a link must not meet: every line's segments (a KD-tree of their midpoints) and
    the links accepted so far. A link may touch the segments that end at its own two end vertices.

    The clearance test probes a link's neighbourhood for line *vertices*: with a clearance under half the
    vertex spacing (termination ratios near 0.3) a line crossing a link between two vertices went unseen,
    and two accepted links could cross each other (knob fuzz: a link along an S+ fold's seam across a
    line, two links crossing at a radial defect, a link over its own chain's first vertex)."""

    def __init__(self, lines: list[np.ndarray]):
        parts = [(l[:-1], l[1:]) for l in lines if len(l) >= 2]
        self.start = np.vstack([p for p, _ in parts]) if parts else np.zeros((0, 2))
        self.stop = np.vstack([q for _, q in parts]) if parts else np.zeros((0, 2))
        self.owner = np.concatenate([np.full(len(l) - 1, k) for k, l in enumerate(lines) if len(l) >= 2]
                                    ) if parts else np.zeros(0, dtype=int)
        half = 0.5 * np.linalg.norm(self.stop - self.start, axis=1)
        self.reach = float(half.max()) if len(half) else 0.0
        self.tree = cKDTree(0.5 * (self.start + self.stop)) if len(half) else None
        # the links accepted so far, a row (x0, y0, x1, y1) each, in a buffer that doubles when full: the
        # test against them runs once per candidate join, and rebuilding the array from a list each time
        # was a fifth of the splice's time on the 40 x 13 mm fold
        self._links = np.zeros((16, 4))
        self._n_links = 0

    @staticmethod
    def _meets(a, b, start, stop) -> bool:
        """Whether a -> b meets one of the segments that does not end at a or b."""
        return kernels.segment_meets_any(float(a[0]), float(a[1]), float(b[0]), float(b[1]),
                                         np.ascontiguousarray(start), np.ascontiguousarray(stop), True)

    def crosses_a_line(self, a: np.ndarray, b: np.ndarray, *, besides: tuple[int, ...] = ()) -> bool:
        """Whether a -> b meets a segment of a line other than those in ``besides`` (line indices)."""
        if self.tree is None:
            return False
        near = self.tree.query_ball_point(0.5 * (a + b), 0.5 * float(np.linalg.norm(b - a)) + self.reach)
        if besides and near:
            near = [i for i in near if self.owner[i] not in besides]
        return bool(near) and self._meets(a, b, self.start[near], self.stop[near])

    def add_link(self, a: np.ndarray, b: np.ndarray) -> None:
        if self._n_links == len(self._links):
            self._links = np.vstack([self._links, np.zeros_like(self._links)])
        self._links[self._n_links] = (a[0], a[1], b[0], b[1])
        self._n_links += 1

    def crosses_a_link(self, a: np.ndarray, b: np.ndarray) -> bool:
        if not self._n_links:
            return False
        links = self._links[:self._n_links]
        return self._meets(a, b, links[:, :2], links[:, 2:])

    def copy(self) -> "_Segments":
        """The same lines (shared, read-only) with links of its own (a trial walk's)."""
        other = copy.copy(self)
        other._links = self._links.copy()
        return other


def _covering(shape):
    """``shape`` grown by a nanometre and prepared: exact "lies inside" tests for joins (``covers``),
    forgiving the rounding of points computed on the boundary."""
    import shapely

    inside = shape.buffer(1e-9)
    shapely.prepare(inside)
    return inside


def _u_turn_candidates(lines: list[np.ndarray], grid: FieldGrid, shape, vertices: _Vertices, ends: np.ndarray,
                       heading: np.ndarray, *, spacing: float, on_edge: float, clearance_mm: float,
                       edge_half_width: float | None, edge_run_max_mm: float) -> list[tuple[int, int]]:
    """The pairs (end, end) of ends of different lines (``heading``: every end's outward heading,
    ``_end_headings``) that are both within ``on_edge`` of the boundary and leave through it
    (``U_TURN_MIN_ANGLE_DEG``), in about the same direction (``U_TURN_PARALLEL_DEG``), lie
    ``U_TURN_MIN_RATIO`` to ``U_TURN_MAX_RATIO`` spacings apart, and whose straight link turns from both
    headings, lies inside ``shape`` (exactly: the grid's interpolated distance cut the valleys of a
    0.19 mm saw-tooth edge by 17 um) and is clear as any link must be
    (``_link_is_clear``: along the edge no farther than ``edge_run_max_mm``, and ``clearance_mm`` from
    every other line, so no line lies between the two).

    They come in walking order: ring by ring of the normalised shape, by the arc position of each turn's
    middle, each ring from the widest gap between its turns. Taken in that order, a turn joining lines
    k and k + 1 uses k + 1's end on that edge and the next one taken there joins k + 2 and k + 3; the
    other edge's turns that would close k, k + 1 into a loop are refused but for k + 1, k + 2, so a strip
    of lines becomes one serpentine. (Sorted by length, turns of equal length fell in end order and a
    10 x 3 mm strip at 80 deg printed as 8 serpentines, at 70 deg as 11. Walked from the ring's first
    vertex, the result hung on how the shape was built: 1 or 6 paths for one rectangle at 60 deg.)"""
    import shapely

    pairs = cKDTree(ends).query_pairs(U_TURN_MAX_RATIO * spacing, output_type="ndarray")
    if not len(pairs):
        return []
    # leaving through the edge: a step of on_edge along the heading goes at least sin(min angle) of it out
    sin_min = np.sin(np.radians(U_TURN_MIN_ANGLE_DEG))
    depth = grid.distance(ends)
    leaves = (np.abs(depth) <= on_edge) & (grid.distance(ends + on_edge * heading) <= depth - sin_min * on_edge)
    e1, e2 = pairs[:, 0], pairs[:, 1]
    chord = ends[e2] - ends[e1]
    length = np.linalg.norm(chord, axis=1)
    along = np.abs(np.stack([np.einsum("ij,ij->i", chord, heading[e1]), np.einsum("ij,ij->i", chord, heading[e2])]))
    ok = ((e1 // 2 != e2 // 2) & leaves[e1] & leaves[e2] & (length >= U_TURN_MIN_RATIO * spacing)
          & (np.einsum("ij,ij->i", heading[e1], heading[e2]) >= np.cos(np.radians(U_TURN_PARALLEL_DEG)))
          & (along.max(axis=0) <= np.cos(np.radians(U_TURN_MIN_ANGLE_DEG)) * length))
    inside = _covering(shape)
    skip = U_TURN_SHORT_STEP_RATIO * spacing
    polylines: dict[int, object] = {}  # each line's shapely form, built once (a line is in about two pairs)

    def polyline(k: int):
        if k not in polylines:
            polylines[k] = shapely.LineString(lines[k])
        return polylines[k]

    # the normalised shape's rings: the same walk whatever vertex and orientation the shape was built with
    rings = [ring for part in shapely.get_parts(shapely.normalize(shape)) for ring in shapely.get_rings(part)]
    found: dict[int, list] = {}
    for k in np.flatnonzero(ok):
        a, b = int(e1[k]), int(e2[k])
        if not inside.covers(shapely.LineString([ends[a], ends[b]])):
            continue
        # The clearance test leaves out the joined lines' own vertices near the joined ends; a ring that
        # the edge clips has its other end there too, and a turn from one ring end crossed the ring's
        # first segment. So neither joined line may meet the turn but at its own end (the turn's first
        # and last bit, as long as a short last step that is dropped before it, are left out), nor the
        # other line (two lines that crossed near a thin strip's edge became one path crossing itself).
        u = chord[k] / length[k]
        inner = shapely.LineString([ends[a] + skip * u, ends[b] - skip * u])
        line_a, line_b = polyline(a // 2), polyline(b // 2)
        if line_a.intersects(inner) or line_b.intersects(inner) or line_a.intersects(line_b):
            continue
        if _link_is_clear(ends[a], ends[b], grid, vertices, (a, b), clearance_mm, edge_half_width,
                          max(edge_run_max_mm, U_TURN_MAX_RATIO * spacing)):
            middle = shapely.Point(0.5 * (ends[a] + ends[b]))
            ring = int(np.argmin([r.distance(middle) for r in rings]))
            found.setdefault(ring, []).append((float(rings[ring].project(middle)), a, b))
    walk = []
    for ring in sorted(found):
        turns = sorted(found[ring])
        at = np.array([t[0] for t in turns])
        # each ring's walk starts after its widest gap between turns (a corner, a side no turn is on), so
        # that no run of turns along an edge is cut in two by where the ring happens to start
        gaps = np.diff(np.append(at, at[0] + rings[ring].length))
        first = (int(np.argmax(gaps)) + 1) % len(turns)
        walk += [(a, b) for _, a, b in turns[first:] + turns[:first]]
    return walk


def _link_is_clear(a: np.ndarray, b: np.ndarray, grid: FieldGrid, vertices: _Vertices, ends: tuple[int, int],
                   clearance_mm: float, edge_half_width: float | None = None,
                   edge_run_max_mm: float = np.inf, trimmed_mm: float = 0.0) -> bool:
    """Whether the straight segment a -> b (joining line ends ``ends``) stays inside the shape, runs along
    its edge (centre within half of ``edge_half_width``) for at most ``edge_run_max_mm``, and keeps
    ``clearance_mm`` from every line: the two joined lines count too, beyond the link's length plus
    the clearance (and ``trimmed_mm``, cut from the ends before joining) from the joined end (a link
    across an azimuthal disk's clipped rings passed over its own line's other end: the path crossed
    itself)."""
    length = float(np.linalg.norm(b - a))
    if length == 0.0:
        return True
    tt = np.linspace(0.0, 1.0, max(7, int(np.ceil(length / (0.25 * clearance_mm))) + 1))
    pr = a[None, :] + tt[:, None] * (b - a)[None, :]
    dist = grid.distance(pr)
    if np.any(dist < -1e-6):
        return False
    # a link that runs along the edge with its centre on it prints half its band outside
    # (into a hole: a 1.5 mm link along a hole's edge put 0.12 mm^2 of bead in the hole);
    # "along" = centre within half the half-width, where over a quarter of the band is out
    if edge_half_width is not None and (dist < 0.5 * edge_half_width).mean() * length > edge_run_max_mm:
        return False
    (a_line, a_from_last), (b_line, b_from_last) = divmod(ends[0], 2), divmod(ends[1], 2)
    return not kernels.blocked_vertex_within(np.ascontiguousarray(pr[1:-1]), clearance_mm, a_line, bool(a_from_last),
                                             b_line, bool(b_from_last), length + clearance_mm + trimmed_mm,
                                             vertices.cells.points, vertices.owner, vertices.arc, vertices.total,
                                             *vertices.cells.binning)


class _Chains:
    """Greedy acyclic pairing of path ends (union-find over paths, each end joined at most once)."""

    def __init__(self, n: int):
        self.parent = list(range(n))
        self.partner: dict[int, int] = {}

    def _find(self, k: int) -> int:
        while self.parent[k] != k:
            self.parent[k] = self.parent[self.parent[k]]
            k = self.parent[k]
        return k

    def copy(self) -> "_Chains":
        other = _Chains(0)
        other.parent, other.partner = list(self.parent), dict(self.partner)
        return other

    def can_join(self, e1: int, e2: int) -> bool:
        return e1 not in self.partner and e2 not in self.partner and self._find(e1 // 2) != self._find(e2 // 2)

    def join(self, e1: int, e2: int) -> None:
        self.parent[self._find(e1 // 2)] = self._find(e2 // 2)
        self.partner[e1] = e2
        self.partner[e2] = e1

    def walk(self, lines: list[np.ndarray], widths: list[np.ndarray] | None):
        """The joined polylines (consecutive paths meet by a straight segment) and their widths."""
        partner = self.partner
        n = len(lines)
        seen = np.zeros(n, dtype=bool)
        chains, chain_widths = [], []
        for k in range(n):
            if seen[k]:
                continue
            # start from a free end of path k's chain; a path with both ends joined is reached later
            start_end = next((e for e in (2 * k, 2 * k + 1) if e not in partner), None)
            if start_end is None:
                continue
            pts, wds = [], []
            e = start_end
            while True:
                p = e // 2
                seen[p] = True
                forward = (e % 2 == 0)  # entering at the start: print it forwards
                pts.append(lines[p] if forward else lines[p][::-1])
                if widths is not None:
                    wds.append(widths[p] if forward else widths[p][::-1])
                exit_end = e + 1 if forward else e - 1
                if exit_end not in partner:
                    break
                e = partner[exit_end]
            chains.append(np.vstack(pts))
            if widths is not None:
                chain_widths.append(np.concatenate(wds))
        # Paths not reached (impossible with acyclic chains) are kept as they are.
        for k in np.flatnonzero(~seen):
            chains.append(lines[k])
            if widths is not None:
                chain_widths.append(widths[k])
        return chains, (chain_widths if widths is not None else None)


def link_paths(lines: list[np.ndarray], grid: FieldGrid, *, link_max_mm: float, link_max_error_deg: float,
               clearance_mm: float, widths: list[np.ndarray] | None = None,
               edge_half_width: float | None = None, edge_run_max_mm: float = np.inf,
               u_turn_spacing: float | None = None, on_edge: float = 0.0, shape=None):
    """Join path ends by printed links; returns (chains, chain_widths), chains being new polylines.

    With ``edge_half_width``, a link may run with its centre within half of it of the boundary for at
    most ``edge_run_max_mm`` of its length (centred on the edge, half its band is printed outside).
    A link must also keep ``clearance_mm`` from every other path (it would print over it otherwise, e.g.
    joining two radii of a radial pattern straight through the defect). With ``u_turn_spacing`` (the
    line spacing) and ``shape``, ends within ``on_edge`` of the boundary may also be joined by U-turns
    along it (``_u_turn_candidates``), where no link that follows the director joins them. With
    ``shape``, a link that comes within two grid cells of the boundary must also lie inside it exactly.
    """
    import shapely

    if u_turn_spacing is not None and (shape is None or not on_edge > 0.0):
        raise ValueError("link_paths: U-turns need the shape and an on_edge distance > 0")
    n = len(lines)
    if n < 2:
        return list(lines), (list(widths) if widths is not None else None)
    vertices = _Vertices(lines, clearance_mm)
    segments = _Segments(lines)
    ends = np.array([[l[0], l[-1]] for l in lines]).reshape(-1, 2)  # end 2k = start of k, 2k+1 = end of k
    # each end's heading once (an end is in many candidate pairs: ~50 per end on the 100 mm radial)
    heading = _end_headings(lines)
    tree = cKDTree(ends)
    pairs = tree.query_pairs(link_max_mm, output_type="ndarray")
    pairs = pairs[(pairs[:, 0] // 2) != (pairs[:, 1] // 2)]
    candidates = []
    if len(pairs):
        a, b = ends[pairs[:, 0]], ends[pairs[:, 1]]
        length = np.linalg.norm(b - a, axis=1)
        chord = (b - a) / np.maximum(length, 1e-12)[:, None]
        h1 = heading[pairs[:, 0]]
        h2 = heading[pairs[:, 1]]
        # the link continues out of one end and into the other (no reversal)
        ok = (np.einsum("ij,ij->i", chord, h1) >= 0.0) & (np.einsum("ij,ij->i", -chord, h2) >= 0.0)
        ok |= length == 0.0
        # Where more than two ends meet, a link shorter than the clearance only runs a path straight on:
        # the radial fan's core rays all start at the centre, and joined there in pairs (um apart, so the
        # chord says nothing) they made paths that turned at it and crossed each other (a fuzz helper's
        # 8 mm disk about (1, 2): three paths through the centre). A diameter (two opposite rays) stays.
        short = np.flatnonzero((length < clearance_mm)
                               & (np.einsum("ij,ij->i", h1, -h2) < np.cos(np.radians(link_max_error_deg))))
        if len(short):
            met = tree.query_ball_point(0.5 * (a[short] + b[short]), clearance_mm, return_length=True)
            ok[short[met > 2]] = False
        t = (np.arange(5) + 0.5) / 5
        probe = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]
        d = grid.director(probe.reshape(-1, 2)).reshape(len(a), 5, 2)
        err = np.degrees(np.arccos(np.clip(np.abs(np.einsum("ikj,ij->ik", d, chord)), 0.0, 1.0))).mean(axis=1)
        err = np.where(length == 0.0, 0.0, err)
        ok &= err <= link_max_error_deg
        inside = None if shape is None else _covering(shape)
        near_edge = grid.distance(np.stack([a, 0.5 * (a + b), b], axis=1)).min(axis=1) < 2.0 * grid.cell_mm
        for k in np.flatnonzero(ok):
            e1, e2 = int(pairs[k, 0]), int(pairs[k, 1])
            if not _link_is_clear(a[k], b[k], grid, vertices, (e1, e2), clearance_mm, edge_half_width,
                                  edge_run_max_mm):
                continue
            # near the boundary the grid's interpolated distance may call inside what is not (it cut a
            # 0.19 mm saw-tooth edge's valleys by 17 um): there the shape itself decides, as for U-turns
            if inside is not None and near_edge[k] and not inside.covers(shapely.LineString([a[k], b[k]])):
                continue
            if segments.crosses_a_line(a[k], b[k]):
                continue
            candidates.append((float(length[k]) * (1.0 + float(err[k]) / 10.0), e1, e2))
    # every link that follows the director first, shortest (and straightest) first; a U-turn only where
    # no such link joins the ends
    candidates.sort()
    chains = _Chains(n)
    for _, e1, e2 in candidates:
        if chains.can_join(e1, e2) and not segments.crosses_a_link(ends[e1], ends[e2]):
            chains.join(e1, e2)
            segments.add_link(ends[e1], ends[e2])
    u_turn_ends = []
    if u_turn_spacing is not None:
        walk = _u_turn_candidates(lines, grid, shape, vertices, ends, heading, spacing=u_turn_spacing,
                                  on_edge=on_edge, clearance_mm=clearance_mm,
                                  edge_half_width=edge_half_width, edge_run_max_mm=edge_run_max_mm)
        # a turn is printed from where its lines' short last steps are dropped (_drop_short_last_steps)
        skip = U_TURN_SHORT_STEP_RATIO * u_turn_spacing
        start = {e: _u_turn_end(lines[e // 2], e % 2 == 1, skip) for pair in walk for e in pair}
        walk = [(e1, e2) for e1, e2 in walk if not segments.crosses_a_line(start[e1], start[e2])]
        # walked both ways round the rings; the way that joins more (fewer paths) is kept, the first on a tie
        best = None
        for order in (walk, walk[::-1]):
            trial, joined, links = chains.copy(), [], segments.copy()
            for e1, e2 in order:
                if trial.can_join(e1, e2) and not links.crosses_a_link(start[e1], start[e2]):
                    trial.join(e1, e2)
                    links.add_link(start[e1], start[e2])
                    joined += [e1, e2]
            if best is None or len(joined) > len(best[1]):
                best = (trial, joined)
        chains, u_turn_ends = best
    if u_turn_ends:
        lines, widths = _drop_short_last_steps(lines, widths, u_turn_ends, U_TURN_SHORT_STEP_RATIO * u_turn_spacing)
    return chains.walk(lines, widths)


def _short_last_step(line: np.ndarray, at_end: bool, shorter_than: float) -> bool:
    """Whether the line's last step at that end is under ``shorter_than`` and goes (a line keeps two
    vertices): ``_drop_short_last_steps`` drops it before a U-turn."""
    if len(line) < 3:
        return False
    last, before = (line[-1], line[-2]) if at_end else (line[0], line[1])
    return bool(np.hypot(*(last - before)) < shorter_than)


def _u_turn_end(line: np.ndarray, at_end: bool, shorter_than: float) -> np.ndarray:
    """Where a U-turn from that end of the line starts once its short last step is dropped."""
    if _short_last_step(line, at_end, shorter_than):
        return line[-2] if at_end else line[1]
    return line[-1] if at_end else line[0]


def _drop_short_last_steps(lines, widths, ends, shorter_than: float):
    """Copies of ``lines`` (and ``widths``) with the last vertex at each of ``ends`` dropped where it is
    under ``shorter_than`` from the one before it (a line keeps two vertices)."""
    lines = list(lines)
    widths = None if widths is None else list(widths)
    for e in ends:
        k, at_end = e // 2, e % 2 == 1
        line = lines[k]
        if _short_last_step(line, at_end, shorter_than):
            cut = slice(0, -1) if at_end else slice(1, None)
            lines[k] = line[cut]
            if widths is not None:
                widths[k] = widths[k][cut]
    return lines, widths


def splice_facing_ends(lines: list[np.ndarray], grid: FieldGrid, shape, *, spacing: float, clearance_mm: float,
                       on_edge: float) -> list[np.ndarray]:
    """Join line ends that face each other nearly in line into one line (before widths are set).

    Ends qualify when neither is within ``on_edge`` of the boundary (a line stopped by the edge is not
    one cut in two, and the segment could cross a small hole), their outward headings are opposite
    within ``SPLICE_FACING_DEG``, they are within ``SPLICE_REACH_RATIO`` spacings, offset sideways by at
    most ``SPLICE_LATERAL_RATIO`` spacings and overlap along the lines by at most
    ``SPLICE_BEHIND_RATIO``. Each end is trimmed back by the length that would make the joining segment
    turn ``SPLICE_TURN_DEG`` from two parallel lines (and undoes an overlap); the join is refused if the
    segment turns more than ``SPLICE_TURN_DEG + SPLICE_TURN_SLACK_DEG`` from either trimmed end (lines at
    an angle), leaves the shape (exactly: the grid's signed distance rounds corners) or comes within
    ``clearance_mm`` of another line. Nearest pairs first; each end joins once and chains stay acyclic
    (a line never joins itself into a ring).
    """
    import shapely

    n = len(lines)
    if n < 2:
        return list(lines)
    ends = np.array([[l[0], l[-1]] for l in lines]).reshape(-1, 2)
    heading = _end_headings(lines)
    pairs = cKDTree(ends).query_pairs(SPLICE_REACH_RATIO * spacing, output_type="ndarray")
    if not len(pairs):
        return list(lines)
    e1, e2 = pairs[:, 0], pairs[:, 1]
    h1, h2 = heading[e1], heading[e2]
    gap = ends[e2] - ends[e1]
    along = np.einsum("ij,ij->i", gap, h1)
    sideways = np.abs(h1[:, 0] * gap[:, 1] - h1[:, 1] * gap[:, 0])
    trim = np.maximum(0.0, 0.5 * (sideways / np.tan(np.radians(SPLICE_TURN_DEG)) - along))
    interior = np.abs(grid.distance(ends)) > on_edge
    ok = ((e1 // 2 != e2 // 2) & interior[e1] & interior[e2]
          & (np.einsum("ij,ij->i", h1, h2) <= -np.cos(np.radians(SPLICE_FACING_DEG)))
          & (sideways <= SPLICE_LATERAL_RATIO * spacing) & (along >= -SPLICE_BEHIND_RATIO * spacing)
          & (trim <= SPLICE_TRIM_RATIO * spacing))
    # vertices a trim removes still count as lines for the clearance: a little conservative
    vertices = _Vertices(lines, clearance_mm)
    arcs = vertices.arcs
    trimmed = [np.zeros(2) for _ in lines]  # arc length cut from (start, end) of each line
    cos_turn = np.cos(np.radians(SPLICE_TURN_DEG + SPLICE_TURN_SLACK_DEG))
    inside = _covering(shape)

    def trimmed_end(e: int, cut: float):
        """Where end e lies after cutting ``cut`` from it and its outward heading there (over a quarter
        spacing), or None if the line would be used up."""
        k, at_end = e // 2, e % 2
        arc = arcs[k]
        keep = arc[-1] - trimmed[k][1 - at_end] - cut
        if keep < spacing:  # keep at least a spacing of the line between its two cuts
            return None
        at, back = (arc[-1] - cut, arc[-1] - cut - 0.25 * spacing) if at_end else (cut, cut + 0.25 * spacing)
        point, behind = (np.array([np.interp(v, arc, lines[k][:, 0]), np.interp(v, arc, lines[k][:, 1])])
                         for v in (at, back))
        out = point - behind
        return point, out / max(np.hypot(out[0], out[1]), 1e-12)

    # the clearance probes vertices: a segment between two of them (a radial line's last step over the
    # +1 defect) or another join can still meet the chord (fuzz: a diameter spliced through the centre
    # crossed a line ending just past it), so chords are also tested against segments and each other
    segments = _Segments(lines)

    def meets_own_far_part(pa, pb, e: int, cut: float) -> bool:
        """Whether the chord meets line e // 2 beyond the segment it leaves from (a hairpin's other leg;
        review: the own lines' segments are left out of ``segments.crosses_a_line``). Kept: segments whose
        vertex nearer the joined end lies farther than the cut from it."""
        k, at_end = e // 2, e % 2
        line, arc = lines[k], arcs[k]
        from_end = arc[-1] - arc if at_end else arc
        nearer = from_end[1:] if at_end else from_end[:-1]  # segment j runs from vertex j to j + 1
        keep = nearer > cut + 1e-9
        return kernels.segment_meets_any(float(pa[0]), float(pa[1]), float(pb[0]), float(pb[1]),
                                         line[:-1][keep], line[1:][keep], False)
    chains = _Chains(n)
    # nearest pairs first (hypot(along, sideways) is the distance between the two ends)
    for k in np.flatnonzero(ok)[np.argsort(np.hypot(along, sideways)[ok], kind="stable")]:
        a, b, cut = int(e1[k]), int(e2[k]), float(trim[k])
        if not chains.can_join(a, b):
            continue
        end_a, end_b = trimmed_end(a, cut), trimmed_end(b, cut)
        if end_a is None or end_b is None:
            continue
        (pa, ha), (pb, hb) = end_a, end_b
        chord = pb - pa
        length = np.hypot(chord[0], chord[1])
        # the path runs out of a along ha, along the chord, and into b against hb
        if length > 0.0 and (chord @ ha < cos_turn * length or -(chord @ hb) < cos_turn * length):
            continue
        if length > 0.0 and not inside.covers(shapely.LineString([pa, pb])):
            continue
        if not _link_is_clear(pa, pb, grid, vertices, (a, b), clearance_mm, trimmed_mm=cut):
            continue
        if (segments.crosses_a_line(pa, pb, besides=(a // 2, b // 2)) or segments.crosses_a_link(pa, pb)
                or meets_own_far_part(pa, pb, a, cut) or meets_own_far_part(pb, pa, b, cut)):
            continue
        segments.add_link(pa, pb)
        chains.join(a, b)
        trimmed[a // 2][a % 2] = cut
        trimmed[b // 2][b % 2] = cut
    if not chains.partner:
        return list(lines)
    cut_lines = [l if not t.any() else cut_by_arc(l, arc, t[0], arc[-1] - t[1])
                 for l, arc, t in zip(lines, arcs, trimmed)]
    return chains.walk(cut_lines, None)[0]


def order_paths(lines: list[np.ndarray], *, start: tuple[float, float] = (0.0, 0.0),
                two_opt_passes: int = 4, neighbours: int = 8):
    """Order and orient paths to shorten travel. Returns (order, reversed_flags, travel_length_mm)."""
    n = len(lines)
    if n == 0:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=bool), 0.0
    ends = np.array([[l[0], l[-1]] for l in lines]).reshape(-1, 2)
    tree = cKDTree(ends)
    used = np.zeros(n, dtype=bool)
    order, flipped = [], []
    pos = np.asarray(start, dtype=float)
    k = min(16, 2 * n)
    for _ in range(n):
        found = None
        kk = k
        while found is None:
            dist, idx = tree.query(pos, k=min(kk, 2 * n))
            idx = np.atleast_1d(idx)
            for e in idx:
                if not used[e // 2]:
                    found = int(e)
                    break
            if kk >= 2 * n and found is None:
                break
            kk *= 4
        p = found // 2
        used[p] = True
        order.append(p)
        rev = found % 2 == 1  # nearest end is the path's end: print it backwards
        flipped.append(rev)
        pos = lines[p][0] if rev else lines[p][-1]
    order = np.array(order)
    flipped = np.array(flipped)
    order, flipped = _two_opt(lines, order, flipped, passes=two_opt_passes, neighbours=neighbours)
    return order, flipped, travel_length(lines, order, flipped)


def _oriented_ends(lines, order, flipped):
    s = np.array([lines[p][-1] if f else lines[p][0] for p, f in zip(order, flipped)])
    e = np.array([lines[p][0] if f else lines[p][-1] for p, f in zip(order, flipped)])
    return s, e


def travel_length(lines, order, flipped) -> float:
    if len(order) < 2:
        return 0.0
    s, e = _oriented_ends(lines, order, flipped)
    return float(np.linalg.norm(s[1:] - e[:-1], axis=1).sum())


def _two_opt(lines, order, flipped, *, passes: int, neighbours: int):
    """2-opt over the tour of oriented paths, candidate moves limited to near neighbours (k-d tree)."""
    n = len(order)
    if n < 3:
        return order, flipped
    order = order.copy()
    flipped = flipped.copy()
    for _ in range(passes):
        s, e = _oriented_ends(lines, order, flipped)
        # the tree gets a copy: s and e are updated in place below (a k-d tree keeps its data array)
        queried = e.copy()
        tree = cKDTree(queried)
        # every end's neighbours in one query; an end a move has since changed is queried again (the
        # same answers as one query per end)
        neighbour_ends = tree.query(queried, k=min(neighbours, n))[1].reshape(n, -1)
        improved = False
        for i in range(n - 1):
            # reverse tour[i+1 .. j]: edges (e_i -> s_{i+1}), (e_j -> s_{j+1}) become (e_i -> e_j), (s_{i+1} -> s_{j+1})
            if e[i, 0] == queried[i, 0] and e[i, 1] == queried[i, 1]:
                cand = neighbour_ends[i]
            else:
                cand = np.atleast_1d(tree.query(e[i], k=min(neighbours, n))[1])
            cand = cand[cand > i]
            while cand.size:
                # the first candidate that shortens the tour is taken, and the ones after it are tried on
                # the changed tour (``kernels.first_two_opt_gain``: one compiled call, not ten numpy ones)
                first = kernels.first_two_opt_gain(s, e, i, np.ascontiguousarray(cand, dtype=np.int64))
                if first < 0:
                    break
                j = int(cand[first])
                order[i + 1:j + 1] = order[i + 1:j + 1][::-1]
                flipped[i + 1:j + 1] = ~flipped[i + 1:j + 1][::-1]
                # the reversed run's paths are printed the other way: their starts are their old ends
                s[i + 1:j + 1], e[i + 1:j + 1] = e[i + 1:j + 1][::-1].copy(), s[i + 1:j + 1][::-1].copy()
                improved = True
                cand = cand[first + 1:]
        if not improved:
            break
    return order, flipped
