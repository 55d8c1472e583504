"""Constant width: bend the traced lines so that neighbours sit one spacing apart.

Streamlines that follow the director exactly cannot keep an even spacing where the field splays: between
two line ends the spacing of neighbours sweeps [r, 2r] x spacing (r the termination ratio), which at a
constant width is holes above one spacing and overlap below (benchmarks/results/slicer.md, second and
fourth passes: no termination ratio beats Vector Slicer's coverage and overlap at once). Letting each
line leave the director by a little closes the wedge a line end leaves and spreads the squeeze before it.

``bend_lines`` moves every vertex by d_i along its normal n_i, the d minimising (residuals in mm)

* seam: for vertex i whose free space on side s (+1 left, -1 right) ends at a neighbour's segment (a, b)
  at distance D (seam point at foot parameter t), ``D - s d_i + c ((1 - t) d_a + t d_b) = spacing``,
  c = n_ab . (s n_i) the part of the neighbour's move along i's side; not where i lies past the
  neighbour's end (ends side by side on an oblique edge are farther apart than the lines);
* edge: where the free space ends at the shape's edge at distance E and the line runs within
  ``BEND_EDGE_MAX_ANGLE_DEG`` of it, ``E - s d_i = line_width / 2`` (the band reaches the edge);
* turn: ``weight (d_{i+1} - d_i) / |v_{i+1} - v_i| = 0`` (the segment's own turn, rad) and
  ``weight g (d_i + d_{i+1}) / 2 = 0`` (the director's turn across the move, g = d psi / d n): the angle
  the move adds to the traced streamline's, which followed the director, is their difference;
  ``weight`` (mm) trades one radian against that many mm of spacing error. It starts at
  ``BEND_WEIGHT_MM`` for the default budget, lower for a larger one (``start_weight``), and is raised
  until the length-weighted mean added angle is within the caller's budget
  (``SliceSettings.bend_max_turn_deg``; unset, ``bend_budget`` sets it from the field's splay);
* prior: ``BEND_PRIOR d_i = 0`` (a vertex with nothing in reach stays put).

One linearisation: in the prototype a second, re-measuring the neighbours after the move, changed
coverage, overlap and error by at most 0.1 % / 0.2 % / 0.08 deg on five bench patterns (seventh pass).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sparse
from scipy.linalg.lapack import dpttrf, dpttrs
from scipy.sparse.linalg import LinearOperator, cg, splu

from .fill import (ON_EDGE_RATIO, densify, is_ring, kept_vertices, line_owner, line_spans, polyline_length,
                   revert_new_crossings, stretch_to_min_path)
from .grid import ROTATION_STEP_RATIO, FieldGrid, sideways_rotation
from .settings import BEND_MAX_MEAN_TURN_DEG
from .spacing import LeastSquares, half_extents, keep_ends_on_boundary, neighbour_seams, stacked_normals

# An edge equation is written only where the line runs within this angle of the edge (the edge contours'
# default): a 1 x 2 mm uniform rectangle at 16 deg bent 0.54 deg at 30, 0.08 deg at 15 (0.0 unbent)
BEND_EDGE_MAX_ANGLE_DEG = 15.0
# The turn weight (mm per rad) the fit starts from (in the seventh pass's prototype scan 0.35 / 0.5 / 0.7
# traded coverage for error, e.g. S+ 97.9 / 8.6 / 2.16, 97.7 / 8.9 / 1.70, 97.4 / 9.4 / 1.35), and how
# many rough solves may search for the weight that keeps the mean added angle within the budget
BEND_WEIGHT_MM = 0.5
# The automatic budget's share of the turn the splay asks for (``splay_turn``; see ``bend_budget``): 0.9 /
# 1.0 / 1.1 gave the arc strip 95.9 / 7.6 / 3.55, 96.0 / 7.4 / 3.74, 96.3 / 7.1 / 4.04 (Vector Slicer's
# error there is 3.8 deg) and the radial disk 97.1 / 10.4 / 2.38, 97.2 / 10.3 / 2.55, 97.3 / 10.2 / 2.72
# (fifteenth pass; with the sixteenth's corner lines the arc strip is 96.19 / 7.78 / 3.54 at 0.9, 96.35 /
# 7.51 / 3.73 at 1.0)
BEND_SPLAY_SHARE = 0.9
BEND_WEIGHT_ROUNDS = 4
# The lowest starting weight (budgets above 0.8 x 5^0.75 = 2.7 deg start here): at 0.0023 mm/rad (a 45 deg budget
# scaled by the turn's law) the conjugate gradients stalled 10 % short of the direct solve on the arc
# strip, with nothing left to regularise the spacing equations but the prior
BEND_WEIGHT_MIN_MM = 0.1
# The mean added angle falls about as weight^-0.75 (the 40 x 13 mm S+ fold's turn: 1.27 deg at 0.5, 1.06
# at 0.63; the arc strip's falls faster): the weight is moved by that law, then by the measured one (secant), to aim
# 5 % inside the budget, until the turn is in the budget's top tenth (two or three solves)
BEND_TURN_EXPONENT = 0.75
BEND_BUDGET_AIM = 0.95
BEND_BUDGET_LOW = 0.9
# A line shorter than min_path (a corner piece running edge to edge) is held where it was traced: moving
# it took a free end 0.05-0.2 mm off the edge, so it no longer read as cut short by the shape
BEND_HELD_PRIOR = 10.0
# x spacing: interior vertices closer than this to the previous one are dropped before bending: moved
# along normals several degrees apart (6-10 deg kinks beside spliced joins), a 0.4-11 um segment flipped
# round and the path crossed itself (review of the seventh pass: 30 paths in 16 of 71 cases)
BEND_MIN_SEGMENT = 0.1
BEND_PRIOR = 0.05  # weight of d_i = 0 against 1 per seam equation: holds a free line, barely moves a seamed one
BEND_MAX_SHIFT_RATIO = 0.5  # x spacing: the most a vertex moves (half-way to a neighbour)
# x spacing: the longest segment bent (traced lines step half a spacing: splitting at 0.5 split a 0.1 mm
# step in two or not by its last bit, so a mirrored director gave other vertices)
BEND_VERTEX_SPACING = 0.75
# Probes per side and halvings for the free space (variable width: 8 and 5): the extents only pick the
# neighbour segment, whose distance is then exact; 3 and 2 against 4 and 5 (with BEND_RTOL) moved four
# bench patterns by under 0.05 % and 0.02 deg and saved a third of the bend's time on the 40 x 13 mm fold
BEND_SAMPLES = 3
BEND_BISECTIONS = 2
BEND_OUTSIDE_TOLERANCE = 0.05  # x line width, as variable width's EDGE_TOLERANCE
# CG to a relative residual of 1e-5 (at 1e-3 three parallel lines came out 5 um off an independent
# minimiser's shifts, tests/test_bend.py); the budget search uses rough 1e-2 solves. With the two-level
# preconditioner (_TwoLevel) the final solve takes 21 iterations on the 40 x 13 mm fold and
# 31 on the 100 x 100 mm radial, where the line solves alone took 107 and 184 and Jacobi over a thousand.
BEND_RTOL = 1e-5
BEND_SEARCH_RTOL = 1e-2
BEND_MAXITER = 1000
BEND_COARSE_VERTICES = 8  # coarse level: chunks of this many vertices (0.8 mm); 4 and 16 took 17 and 25 iterations


class _TwoLevel:
    """Preconditioners for data + weight^2 turn, for any weight: each line's own neighbouring vertices
    (tridiagonal, factorised), plus a coarse correction on chunks of ``BEND_COARSE_VERTICES`` vertices of
    a line moving together (the smooth sideways modes across many lines, on which the line solves alone
    converge slowly: the 100 x 100 mm radial needed 184 iterations). The pieces that do not depend on
    the weight (the tridiagonal parts, the coarse products) are formed once."""

    def __init__(self, data_matrix: sparse.csr_matrix, turn_matrix: sparse.csr_matrix, owner: np.ndarray):
        n = data_matrix.shape[0]
        same_line = owner[1:] == owner[:-1]

        def tridiagonal(matrix):  # (diagonal, superdiagonal within lines)
            return matrix.diagonal(), np.where(same_line, matrix.diagonal(1), 0.0)

        start = np.r_[True, ~same_line]
        local = np.arange(n) - np.maximum.accumulate(np.where(start, np.arange(n), 0))
        chunk = np.cumsum(start | (local % BEND_COARSE_VERTICES == 0)) - 1
        self.prolong = sparse.csr_matrix((np.ones(n), (np.arange(n), chunk)), shape=(n, int(chunk[-1]) + 1))
        self.parts = [(tridiagonal(m), (self.prolong.T @ m @ self.prolong).tocsc()) for m in (data_matrix, turn_matrix)]

    def at(self, weight: float, *, two_level: bool) -> LinearOperator:
        """Two levels for the final solve; the rough search solves (rtol 1e-2, warm started) converge in
        tens of iterations on the line level alone, cheaper than factorising the coarse level each time."""
        (line_d, coarse_d), (line_t, coarse_t) = self.parts
        w2 = weight * weight
        # The line level is the sum of each equation's positive semidefinite part on it plus the prior
        # (> 0 at every vertex): positive definite, so LAPACK's tridiagonal LDL^T, whose factor and
        # solve take a fortieth and a third of a sparse LU's: the 100 x 100 mm radial's bend 7.8 -> 6.5 s
        d, e, info = dpttrf(line_d[0] + w2 * line_t[0], line_d[1] + w2 * line_t[1])
        if info != 0:
            raise RuntimeError(f"bend: the line-level matrix is not positive definite (LAPACK dpttrf info {info})")
        n = self.prolong.shape[0]

        def line_solve(r):
            return dpttrs(d, e, np.ravel(r))[0]

        if not two_level:
            return LinearOperator((n, n), line_solve)
        coarse = splu((coarse_d + w2 * coarse_t).tocsc())
        prolong = self.prolong

        def apply(r):
            r = np.ravel(r)
            return line_solve(r) + prolong @ coarse.solve(prolong.T @ r)

        return LinearOperator((n, n), apply)


def _spacing_equations(lines: list[np.ndarray], grid: FieldGrid, *, spacing: float,
                       line_width: float, held=None, to_edges: bool = True) -> LeastSquares:
    """The seam, edge and prior equations of the module doc (unknowns: the flat vertex shifts); without
    the edge equations if not ``to_edges``."""
    cap = spacing  # neighbours up to two spacings away are seen (a line end's wedge is 2 r < 2 spacings)
    tolerance = BEND_OUTSIDE_TOLERANCE * line_width
    extents = half_extents(lines, grid, spacing=spacing, cap=cap, outside_tolerance=tolerance,
                           samples=BEND_SAMPLES, bisections=BEND_BISECTIONS, tree_step_ratio=BEND_VERTEX_SPACING)
    verts = np.vstack(lines)
    # The edge equation holds only where the line runs along the edge, within BEND_EDGE_MAX_ANGLE_DEG:
    # there the edge's nearest point is about as far as along the normal (distance >= reach x cos).
    # Where a line meets the edge at an angle (or runs into a corner), the normal reaches the edge
    # sooner (or later) with no band side off it, and a vertex on the edge (a line's end) has no band
    # side to put there at all.
    to_edge = grid.distance(verts)
    along_cos = np.cos(np.radians(BEND_EDGE_MAX_ANGLE_DEG))
    system = LeastSquares()
    for side in neighbour_seams(lines, extents, grid, spacing=spacing, cap=cap, outside_tolerance=tolerance):
        edge = side.edge
        keep = (to_edge[edge] > tolerance) & (to_edge[edge] >= along_cos * side.edge_reach) & to_edges
        system.add([(edge[keep], -side.sign)], 0.5 * line_width - side.edge_reach[keep])
        # nor past a neighbour's end: two lines ending obliquely on one edge are a spacing apart, but
        # each end is farther than that from the other's end (a uniform field at 27 deg drifted sideways)
        seam = ~side.beyond_end
        c = side.sign * np.einsum("ij,ij->i", side.segment_normal[seam], side.normal[seam])
        a, b, t = side.a[seam], side.b[seam], side.t[seam]
        system.add([(side.vertex[seam], -side.sign), (a, c * (1.0 - t)), (b, c * t)], spacing - side.distance[seam])
    prior = np.full(len(verts), BEND_PRIOR)
    if held is not None:
        prior[np.repeat(np.asarray(held, dtype=bool), [len(l) for l in lines])] = BEND_HELD_PRIOR
    system.add([(np.arange(len(verts)), prior)], np.zeros(len(verts)))
    return system


def _turn_equations(lines: list[np.ndarray], grid: FieldGrid, spacing: float):
    """The added director error at unit weight per segment, and a closed ring's tie of its first to its
    last vertex; with the pairs (i, i + 1) along the lines, their lengths and the error's matrix rows.

    Moving vertices i, i + 1 by d_i, d_{i+1} along the normal turns the segment by (d_{i+1} - d_i) / L and
    puts it where the director has turned by g d_mid (g = ``sideways_rotation`` at the segment): the
    angle it adds to the director is (d_{i+1} - d_i) / L - g (d_i + d_{i+1}) / 2 (a curved line moved
    sideways in a splayed field turns away from the director without turning itself). The traced
    line's own angle to the director (an edge contour's up to 15 deg) is not the bend's to change."""
    verts = np.vstack(lines)
    owner = line_owner(lines)
    along = np.flatnonzero(owner[:-1] == owner[1:])
    seg = verts[along + 1] - verts[along]
    segment = np.linalg.norm(seg, axis=1)
    # a repeated vertex (zero-length segment) is tied to its neighbour as if a quarter step away,
    # not infinitely stiffly (which would stall the solver)
    floor = 0.25 * float(np.median(segment)) if len(segment) else 1.0
    per_length = 1.0 / np.maximum(segment, floor)
    normal = np.stack([-seg[:, 1], seg[:, 0]], axis=1) / np.maximum(segment, 1e-12)[:, None]
    g = sideways_rotation(grid, 0.5 * (verts[along] + verts[along + 1]), normal, ROTATION_STEP_RATIO * spacing)
    system = LeastSquares()
    # the turn and the director's turn are paid for apart (the sum of their squares), not as their
    # difference: where the director turns fast across the lines (the arc strip's edge, g capped at
    # 20 rad/mm) the difference let shifts grow along a line with no cost, far outside the
    # linearisation (a 1 mm arc strip lost 7 % coverage)
    system.add([(along, -per_length), (along + 1, per_length)], np.zeros(len(along)))
    system.add([(along, 0.5 * g), (along + 1, 0.5 * g)], np.zeros(len(along)))
    # a ring's first and last vertex are one point: tied as stiffly as the stiffest turn
    first, last = line_spans([len(l) for l in lines])
    ring = np.array([is_ring(l) for l in lines], dtype=bool)
    system.add([(first[ring], 1.0 / floor), (last[ring], -1.0 / floor)], np.zeros(int(ring.sum())))
    return system, along, segment, (per_length, g)


def start_weight(max_mean_turn_deg: float) -> float:
    """The turn weight (mm/rad) the search starts from, and never goes below: ``BEND_WEIGHT_MM`` at the
    default budget, scaled by the turn's law (mean added angle ~ weight^-``BEND_TURN_EXPONENT``) for
    another budget. A pattern whose mean added angle is within the budget at this weight keeps it: the
    azimuthal disk and the A- fold, under budget at 0.5, only gained error when the weight was lowered
    to fill the budget (0.36 -> 0.42 and 0.77 -> 0.90 deg, coverage unchanged). Without the scaling a
    budget above about 1.6 deg bent no more than 1.6 (the radial disk's turn at 0.5 mm/rad). Not below
    ``BEND_WEIGHT_MIN_MM``, and a smaller budget starts at ``BEND_WEIGHT_MM`` too (started higher, a
    pattern within it at once kept the high weight and left the budget unused: the arc strip's mean
    turn at a 0.2 deg budget 0.195 -> 0.135 deg, review)."""
    scaled = BEND_WEIGHT_MM * (max(max_mean_turn_deg, 1e-12) / BEND_MAX_MEAN_TURN_DEG) ** (-1.0 / BEND_TURN_EXPONENT)
    return min(max(scaled, BEND_WEIGHT_MIN_MM), BEND_WEIGHT_MM)


def splay_turn(g: np.ndarray, segment: np.ndarray, spacing: float) -> float:
    """The turn (rad) the field asks of lines that keep their spacing: the length-weighted mean over the
    segments of spacing |g| / 2. Where the director turns at g = d psi / d n across the lines (the
    splay: div n = d psi / d n), neighbours one spacing apart drift apart at spacing x g per mm
    of length; each holding its half of the spacing turns spacing g / 2 away from the director. Twice the
    error floor at spacing = line width (``quality.director_error_floor``: g w / 4); capped at pi / 4 per
    segment as that is, so a defect core does not set the whole pattern's budget."""
    total = float(segment.sum())
    if total <= 0.0:
        return 0.0
    return float(np.minimum(0.5 * spacing * np.abs(g), 0.25 * np.pi) @ segment / total)


def bend_budget(max_mean_turn_deg: float | None, splay: float) -> float:
    """The mean added angle (rad) the bend may spend: ``max_mean_turn_deg`` if given, else (the default)
    ``BEND_SPLAY_SHARE`` x the lines' ``splay_turn``, within [``BEND_MAX_MEAN_TURN_DEG``,
    ``bend_auto_max_deg()``].

    Why it follows the splay: a fixed 0.8 deg kept every 6.5 x 16 mm fold under the 2 deg error target,
    but left the radial disk (splay turn 2.2 deg) at 96.1 / 11.5 %, under Vector Slicer's 97 / 11 on both.
    Those folds ask for 0.4-0.9 deg: S+, A+ and A- keep 0.8 (unchanged), S- gets 0.82 (98.27 / 10.26 / 1.15 ->
    98.27 / 10.24 / 1.16); the radial disk gets 2.0 deg (97.1 / 10.4 /
    2.4 deg), the arc strip 2.3 (94.3 / 9.1 / 2.44 -> 95.9 / 7.6 / 3.55). Small folds pay in error: 3 x 6 mm
    S+ 93.4 / 8.6 / 1.74 -> 94.2 / 7.7 / 2.32 (results file, fifteenth pass)."""
    if max_mean_turn_deg is not None:
        return float(np.radians(max_mean_turn_deg))
    low, high = np.radians(BEND_MAX_MEAN_TURN_DEG), np.radians(bend_auto_max_deg())
    return float(min(max(BEND_SPLAY_SHARE * splay, low), high))


def bend_auto_max_deg() -> float:
    """The largest automatic budget (deg): the one whose starting weight (``start_weight``) reaches
    ``BEND_WEIGHT_MIN_MM`` (2.7 deg); the search cannot aim above it, and on a 1 mm arc strip (splay
    turn 5.7 deg) spending 5 deg bought 93.2 / 18.4 % for 4.5 deg error against 92.6 / 19.9 / 3.4 at 2.5."""
    return BEND_MAX_MEAN_TURN_DEG * (BEND_WEIGHT_MM / BEND_WEIGHT_MIN_MM) ** BEND_TURN_EXPONENT


def bend_shifts(lines: list[np.ndarray], grid: FieldGrid, *, spacing: float, line_width: float,
                max_mean_turn_deg: float | None, held=None, to_edges: bool = True) -> list[np.ndarray]:
    """Per line, the shift d (mm) of each vertex along its normal (the least squares in the module doc).

    The turn weight starts at ``start_weight`` and is raised (up to ``BEND_WEIGHT_ROUNDS`` solves)
    while the length-weighted mean of the added director error (``_turn_equations``) exceeds the
    budget (``bend_budget``: ``max_mean_turn_deg``, or from the splay if None): small or strongly
    splayed patterns would otherwise spend more director error than the even spacing is worth.
    ``held``: per line, True to keep it where it is (a strong prior).
    ``to_edges``: False drops the edge equations (an offset layer, whose lines keep to the layer below)."""
    n = sum(len(l) for l in lines)
    owner = line_owner(lines)
    data_matrix, rhs = _spacing_equations(lines, grid, spacing=spacing, line_width=line_width,
                                          held=held, to_edges=to_edges).normal_equations(n)
    turns, along, segment, (per_length, g) = _turn_equations(lines, grid, spacing)
    turn_matrix, _ = turns.normal_equations(n)

    def added_error(shift):  # length-weighted mean of the angle the shifts add to the director
        angle = (shift[along + 1] - shift[along]) * per_length - 0.5 * g * (shift[along] + shift[along + 1])
        return float(np.abs(angle) @ segment / max(segment.sum(), 1e-12))

    budget = bend_budget(max_mean_turn_deg, splay_turn(g, segment, spacing))

    preconditioner = _TwoLevel(data_matrix, turn_matrix, owner)

    def solve(log_weight, start, rtol):
        weight = np.exp(log_weight)
        normal_matrix = (data_matrix + weight * weight * turn_matrix).tocsr()
        shift, _info = cg(normal_matrix, rhs, x0=start, rtol=rtol, maxiter=BEND_MAXITER,
                          M=preconditioner.at(weight, two_level=rtol < BEND_SEARCH_RTOL))
        shift = np.clip(shift, -BEND_MAX_SHIFT_RATIO * spacing, BEND_MAX_SHIFT_RATIO * spacing)
        return shift, added_error(shift)

    # The weight is searched on rough solves (their mean added angle is within a few % of the exact
    # one's), then the chosen weight is solved to BEND_RTOL from the rough solution.
    log_weight, exponent = np.log(start_weight(np.degrees(budget))), BEND_TURN_EXPONENT
    log_floor = log_weight
    tried = []  # (log weight, mean added angle, shifts)
    for _ in range(BEND_WEIGHT_ROUNDS):
        shift, mean_turn = solve(log_weight, tried[-1][2] if tried else None, BEND_SEARCH_RTOL)
        tried.append((log_weight, mean_turn, shift))
        # done: within the budget at the starting weight (never lowered below it), or in its top tenth
        if mean_turn == 0.0 or (mean_turn <= budget and (len(tried) == 1 or mean_turn >= BEND_BUDGET_LOW * budget)):
            break
        if len(tried) > 1:  # the turn's measured response to the weight (log-log secant)
            (w0, t0, _), (w1, t1, _) = tried[-2:]
            if w1 != w0 and t0 > 0.0 and t1 > 0.0:
                exponent = float(np.clip((np.log(t0) - np.log(t1)) / (w1 - w0), 0.25, 4.0))
        log_weight = max(log_weight + np.log(mean_turn / (BEND_BUDGET_AIM * budget)) / exponent, log_floor)
    within = [t for t in tried if t[1] <= budget]
    log_weight, _, rough = max(within, key=lambda t: t[1]) if within else min(tried, key=lambda t: t[1])
    shift, _ = solve(log_weight, rough, BEND_RTOL)
    return np.split(shift, np.cumsum([len(l) for l in lines])[:-1])


def _as_bent(lines: list[np.ndarray], spacing: float) -> list[np.ndarray]:
    """The lines as the bend works on them: vertices at most ``BEND_VERTEX_SPACING`` spacings apart,
    interior ones closer than ``BEND_MIN_SEGMENT`` spacings to the previous one dropped."""
    lines = [densify(l, BEND_VERTEX_SPACING * spacing) for l in lines]
    return [l[kept_vertices(l, BEND_MIN_SEGMENT * spacing)] for l in lines]


def lines_bend_budget_deg(lines: list[np.ndarray], grid: FieldGrid, *, spacing: float,
                          max_mean_turn_deg: float | None) -> float:
    """The budget (deg) ``bend_lines`` spends on these traced lines: ``max_mean_turn_deg`` if given, else
    ``bend_budget`` of their ``splay_turn``, measured on the lines as the bend works on them. The slicer
    passes it to ``bend_lines`` explicitly and reports it (``slice.bend_budget_deg``): unset, the budget
    depends on the field."""
    if max_mean_turn_deg is not None:
        return float(max_mean_turn_deg)
    _, _, segment, (_, g) = _turn_equations(_as_bent(lines, spacing), grid, spacing)
    return float(np.degrees(bend_budget(None, splay_turn(g, segment, spacing))))


def bend_lines(lines: list[np.ndarray], grid: FieldGrid, *, spacing: float, line_width: float,
               max_mean_turn_deg: float | None, min_path: float, to_edges: bool = True) -> list[np.ndarray]:
    """``lines`` bent towards an even spacing (module doc; ``to_edges`` as in ``bend_shifts``). Ends that
    were on the boundary stay on it,
    and a line at least ``min_path`` long stays so: bending a line shortens it where it moves towards
    its centre of curvature (a 1 mm line across the S+ fold's seam came out 0.976 mm), so its free ends
    are moved out along their tangents by what it lost."""
    if not lines:
        return lines
    lines = _as_bent(lines, spacing)
    long_enough = [polyline_length(l) >= min_path for l in lines]
    shifts = bend_shifts(lines, grid, spacing=spacing, line_width=line_width, max_mean_turn_deg=max_mean_turn_deg,
                         held=[not k for k in long_enough], to_edges=to_edges)
    normals = np.split(stacked_normals(lines), np.cumsum([len(l) for l in lines])[:-1])
    moved = [l + d[:, None] * n for l, d, n in zip(lines, shifts, normals)]
    for k, (l, m) in enumerate(zip(lines, moved)):
        if is_ring(l):
            m[-1] = m[0]  # a ring stays closed (the end normals differ in their one-sided differences)
        if np.any(np.einsum("ij,ij->i", np.diff(l, axis=0), np.diff(m, axis=0)) <= 0.0):
            moved[k] = l.copy()  # a segment turned round: this line stays unbent rather than fold over
    on_edge = ON_EDGE_RATIO * line_width
    moved = keep_ends_on_boundary(lines, moved, grid, reach=spacing, on_edge=on_edge)
    # held lines come back exactly as traced: moved by micrometres, an end on an edge the line runs
    # along (a 0.3 mm piece on a hole's top edge) was slid 0.2 mm along it by keep_ends_on_boundary
    long = [k for k, keep in enumerate(long_enough) if keep]
    out = list(lines)
    inside = [None] * len(lines)  # each kept bent line as the clamp will leave it (measured once, used twice)
    for k, m in zip(long, stretch_to_min_path([moved[k] for k in long], grid, min_path,
                                              within=BEND_MAX_SHIFT_RATIO * spacing, on_edge=on_edge)):
        # what stretching cannot give back, the line keeps unbent: a ring has no free end (an azimuthal
        # disk's r = 0.16 mm ring at 0.3 mm lines, moved inwards: 1.02 -> 0.88 mm; at 0.35 mm lines one
        # fell under pi line widths), and an open line pulled towards a spiral's centre lost more than
        # the stretch's reach (1.32 -> 0.49 mm, fuzz round 9)
        # (judged as the clamp onto the shape will leave it: an end the stretch pushed 59 um out over an A+
        # fold's end came back 46 um short of min_path, fuzz of the fifteenth pass)
        pulled = _pulled_inside(m, grid)
        if polyline_length(pulled) >= _length_floor(lines[k], min_path, line_width):
            out[k], inside[k] = m, pulled
    # A line that bending makes cross itself or another stays unbent: a ring round a defect 0.3 mm from an
    # edge, clipped by it into an open line with its ends 27 um apart there, had those ends moved across
    # each other (each by its own neighbours' seams; the segment-turn test above sees each segment
    # alone), and ends meeting near holes, slots and seams were moved across each other's lines (fuzz
    # round 16: 7 of 1182 random slices). Judged as the clamp onto the shape will leave them: a bent
    # 3-vertex line went round its neighbour's end outside the shape, crossing nothing, and clamped back
    # it crossed that end (review of fuzz round 16)
    judged = revert_new_crossings(lines, [p if p is not None else _pulled_inside(m, grid)
                                          for p, m in zip(inside, out)])
    return [lines[k] if judged[k] is lines[k] else out[k] for k in range(len(lines))]


def _pulled_inside(line: np.ndarray, grid: FieldGrid) -> np.ndarray:
    """``line`` with every vertex outside the shape (by the grid's distance) moved along the boundary's
    inward normal onto it: about where ``clamp_into_shape`` will put it; ``line`` itself if none is out."""
    depth = grid.distance(line)
    out = depth < 0.0
    if not out.any():
        return line
    moved = line.copy()
    moved[out] -= depth[out, None] * grid.boundary_normal(line[out])
    return moved


def _length_floor(line: np.ndarray, min_path: float, line_width: float) -> float:
    """The length a bent line must keep: min_path, and for a ring also the pi line widths a printable ring
    has (the fill's rule), but never more than the traced line had (to rounding)."""
    floor = min_path
    if is_ring(line):
        floor = max(floor, np.pi * line_width)
    return min(floor, polyline_length(line)) - 1e-9
