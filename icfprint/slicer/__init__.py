"""Slicer: a director field to evenly spaced extrusion paths, with quality metrics.

``slice_field(field, settings)`` -> :class:`icfprint.toolpaths.Toolpaths`;
``slice_quality(toolpaths, field)`` -> the report's ``slice`` section.
Method: ``fill`` (evenly spaced streamlines), ``spacing`` (variable width), ``bend`` (constant width
bent towards an even spacing), ``order`` (links, travel), ``layers`` (stacking), ``quality``
(rasteriser).
"""
from __future__ import annotations

import functools
import math

import numpy as np

from .fill import (AT_BOUNDARY_RATIO, CONTOUR_BAND_MIN_PRINTED, CONTOUR_REACH_RATIO, HARD_RATIO,
                   LENGTH_SLACK_RATIO, MIN_PATH_MARGIN, ON_EDGE_RATIO, clamp_into_shape, crossing_pairs,
                   dropped_contour_printed_share, exact_crossing_pairs, fill_streamlines, follow_the_edge,
                   kept_vertices, layer_contours, polyline_length, revert_new_crossings, segments_leaving,
                   stretched_clear_of_others, stretch_to_min_path, valid_runs)
from .grid import sample_field
from .layers import HalfSpacingLock, LayerPaths, assemble, offset_seeds, sliver_contours, under_slivers
from .order import EDGE_RUN_RATIO, link_paths, order_paths, splice_facing_ends
from .quality import PIXELS_PER_LINE, director_error_floor, paint, raster_metrics
from .settings import SliceSettings
from .bend import bend_lines, lines_bend_budget_deg
from .ends import overshoot_oblique_ends
from . import fan
from .fan import ON_SHAPE_MM, fan_lines, plan_fan, radial_centre
from .spacing import variable_widths

__all__ = ["SliceSettings", "slice_field", "slice_quality", "slice_layer"]

# When a radial field is printed as a fan (``fan_centre``): the shape reaches this many line widths from
# its centre, the width range spans at least this factor, and the rays' flat ends leave at most this
# share of the shape in wedges where they cross its edges obliquely (``fan.wedge_share``: 0.4 % on a
# 10 mm square about its centre, 1.1 % on an L, 1.9 % on a 10 x 2 mm strip, whose fans print better than
# the streamlines; 9.7 % on a 23 x 0.7 mm strip, whose fan does not)
FAN_MIN_REACH_RATIO = 5.0
FAN_MIN_WIDTH_RATIO = 1.8
FAN_MAX_WEDGE_SHARE = 0.03
# deg: the least angle a shape may span seen from a centre on its edge (``fan.angle_inside``, a line width
# from it). The edges through the centre run along rays, and the fan's rays, spaced by its own angle,
# leave a sliver beside each: from 90 deg up (a square's corner, a half disk, an L's inner corner) the fan
# still prints better than the streamlines (10 mm square: 99.49 / 1.27 / 0.44 against 99.40 / 1.90 /
# 0.81), in narrower wedges it does not (measured before ``fan.edge_phase``: a 45 deg pie of radius 5 mm
# 97.79 / 5.26 / 1.07 against 99.22 / 2.49 / 1.74; a 60 deg triangle 98.49 / 2.25 / 0.49 against 99.24 /
# 1.74 / 0.90)
FAN_MIN_EDGE_ANGLE_DEG = 75.0
# mm: a fitted radial centre this near the shape's edge is put on it (``_onto_a_near_edge``): a twentieth
# of a 0.2 mm line, above a pixel pattern's fitting error (0.1-4 um), where a centre just inside the edge
# would start rays towards it shorter than any print
FAN_CENTRE_SNAP_MM = 0.01
FOLLOW_EDGE_MAX_DETOUR_RATIO = 2.0  # x line width: the longest detour along the edge (fill.follow_the_edge)
GRID_CELLS_PER_SPACING = 4  # field sampled at spacing/4 (0.05 mm at 0.2 mm lines)
# An offset layer printing less than this x the even layer's length is not used: where the offset fits
# at all, it prints about as much as layer 0 (a 1 mm strip: 4 lines to 5, 0.8; 0.6 mm: 2 to 3, 0.67);
# where it does not, it prints stubs (a 0.25 mm strip: two 0.15 mm pieces, 0.03) or one line for two
# (0.35-0.45 mm strips: 0.5 to within float rounding, which decided at 0.5; review: a 0.4 mm strip
# turned 0.2 rad kept its odd layer, with the edge contours 99 / 49.5 % against layer 0's 100 / 0 %)
OFFSET_MIN_LENGTH_RATIO = 0.6
# The shortest step a path keeps (mm): ten times the 0.1 um the G-code writer rounds X and Y to, so every
# written print move moves
MIN_STEP_MM = 1e-3
# How far a path's segment may leave the shape (mm): the 0.1 um the G-code rounds to (chords of a curved
# edge between vertices on it sag 0.01-0.15 um outside)
OUTSIDE_TOLERANCE_MM = 1e-4
# x line width: a vertex the final clamp would move farther than this onto the edge is dropped instead
# where the clamp makes paths cross (the bend pushed the ones that did 0.07-0.12 mm out, knob fuzz); a
# U-turn's vertices a few um outside are still clamped
CLAMP_DROP_RATIO = 0.1


class ShapeTooSmall(ValueError):
    """No path of the line width fits in the shape (a clear input error, exit status 2)."""


def _check_field(field) -> None:
    for attr in ("shape", "bounds", "angle"):
        if not hasattr(field, attr):
            raise ValueError(f"field must be a DirectorField (missing .{attr}), got {type(field).__name__}")


def region_seams(field) -> list:
    """Shared boundaries of the field's regions (e.g. a fold's seam), as shapely LineStrings."""
    import shapely

    regions = getattr(field, "regions", ())
    out = []
    for a in range(len(regions)):
        for b in range(a + 1, len(regions)):
            shared = shapely.line_merge(shapely.intersection(regions[a].polygon.boundary, regions[b].polygon.boundary))
            for part in getattr(shared, "geoms", [shared]):
                if part.geom_type == "LineString" and not part.is_empty:
                    out.append(part)
    return out


def fan_centre(field, grid, settings: SliceSettings):
    """The centre of ``field`` (sampled on ``grid``) if it is radial and printed as a fan of rays, else
    None: at variable width with ``radial_fan``, where the fan prints better than the streamlines (the
    rules below, with ``FAN_MIN_WIDTH_RATIO``, ``FAN_MAX_WEDGE_SHARE`` and ``FAN_MIN_REACH_RATIO``)."""
    import shapely

    if not (settings.variable_width and settings.radial_fan):
        return None
    narrowest, widest = settings.width_range
    # A level's bands span a factor 2 in width (new rays start where their neighbours are twice the
    # narrowest): a narrower range clamps them and leaves holes. On the 5 mm disk and a 10 mm square
    # 0.7-1.3, 0.75-1.4 and 0.8-1.5 still print better than the streamlines (coverage within 0.2 %,
    # overlap 0.1-0.8 % against 3-3.8 %), 0.8-1.2 does not (95.2 / 94.7 % against 98.1 / 98.3 %)
    if widest < FAN_MIN_WIDTH_RATIO * narrowest:
        return None
    centre = radial_centre(grid)
    if centre is None:
        return None
    centre = _onto_a_near_edge(field.shape, centre)
    point = shapely.Point(centre)
    # A centre on the shape's edge (within ON_SHAPE_MM: a fitted corner lands 1e-14 mm off it, either
    # side) starts every ray inwards, none towards a near edge
    to_edge = field.shape.boundary.distance(point)
    on_edge = to_edge < ON_SHAPE_MM
    # Outside the shape's hull the rays sweep a narrow sector whose bounding edges they cross at grazing
    # angles, where a flat bead end leaves a wedge unprinted (a 6 x 4 mm box 50 mm from the centre:
    # 98.1 % coverage against the streamlines' 99.8 %, whose contour lines run along such edges).
    if not (on_edge or field.shape.convex_hull.intersects(point)):
        return None
    # Rays that cross the edges obliquely leave wedges at their flat ends, which the streamlines avoid
    # by running along such edges (a 23 x 0.7 mm strip: 94.1 % coverage against 98.6 %)
    if fan.wedge_share(field.shape, centre, settings.line_width_mm, sample_mm=settings.spacing_mm) > FAN_MAX_WEDGE_SHARE:
        return None
    # A shape a few beads across is mostly the fan's core, where the rays crowd (a 1.2 mm polygon at
    # 0.42 mm lines: 68 / 9.4 % coverage / overlap against the streamlines' 75 / 0.7 %)
    if fan.farthest(field.shape, centre) < FAN_MIN_REACH_RATIO * settings.line_width_mm:
        return None
    # A centre inside the shape nearer than min_path to its edge starts rays towards it that end sooner;
    # streamlines run through the defect instead (a 5 mm disk centred 0.2 mm from its rim: shortest path
    # 0.44 mm as a fan). On the edge no ray starts towards it, and the fan prints better than the
    # streamlines (a 10 mm square about its corner 99.49 / 1.27 / 0.44 against 99.40 / 1.90 / 0.81, a
    # half disk about the middle of its flat edge 99.69 / 1.63 / 0.99 against 99.29 / 2.96 / 1.60; its
    # spill is higher, 1.1-1.9 % against 0.2-0.6 %: the bands beside the edges print the widest width).
    if not on_edge and field.shape.distance(point) < ON_SHAPE_MM and to_edge < settings.min_path_mm:
        return None
    if on_edge and (fan.angle_inside(field.shape, centre, settings.line_width_mm)
                    < math.radians(FAN_MIN_EDGE_ANGLE_DEG)):
        return None
    return centre


def _onto_a_near_edge(shape, centre: tuple[float, float]) -> tuple[float, float]:
    """``centre`` moved onto the shape's edge where it is within FAN_CENTRE_SNAP_MM of it: onto the nearest
    corner of the edge within that, else the nearest point. A centre fitted to a pixel pattern lands
    0.1-4 um off its true place (review: a 6 mm square radial about its corner, at 0.1 mm pixels, fitted
    2.9 um outside the corner, and a half disk about the middle of its flat edge 0.14 um outside: both
    printed as streamlines, where their analytic fields print better as fans)."""
    import shapely
    from shapely.ops import nearest_points

    point = shapely.Point(centre)
    boundary = shape.boundary
    if boundary.distance(point) >= FAN_CENTRE_SNAP_MM:
        return centre
    corners = shapely.get_coordinates(boundary)
    gap = np.hypot(corners[:, 0] - centre[0], corners[:, 1] - centre[1])
    if gap.min() < FAN_CENTRE_SNAP_MM:
        x, y = corners[int(np.argmin(gap))]
    else:
        nearest = nearest_points(boundary, point)[0]
        x, y = nearest.x, nearest.y
    return (float(x), float(y))


def plan_layer_fan(field, grid, settings: SliceSettings):
    """The fan every layer of ``field`` prints (``fan.plan_fan``; in spacing units, see ``_fan_layer``),
    or None where its layers are streamlines (``fan_centre``)."""
    centre = fan_centre(field, grid, settings)
    if centre is None:
        return None
    narrowest, widest = (v * settings.spacing_mm for v in settings.width_range)
    # None where no ray is longer than a line width (a ring narrower than one round the centre):
    # streamlines on every layer (the offset layer too starts half a spacing beside layer 0's lines)
    return plan_fan(field.shape, centre, narrowest=narrowest, widest=widest, min_path=settings.min_path_mm,
                    shortest=settings.line_width_mm)


def _fan_layer(field, settings: SliceSettings, plan, phase: float):
    """The rays and widths of the fan ``plan``; ``phase`` turns it by that fraction of the outer level's
    angle between rays (0.5 on offset layers: between the even layer's outer rays). The fan is laid out
    at the spacing, its bands tiling at ``width_range`` x spacing, and each band is printed as wide as it
    is within the widths the range allows the line (``width_range`` x line width), as the streamlines'
    variable widths follow their spacing within it: wider where the spacing exceeds the line width (holes
    where even the widest cannot fill), narrower where it is less (overlap)."""
    s = settings
    narrowest, widest = (v * s.spacing_mm for v in s.width_range)
    low, high = (v * s.line_width_mm for v in s.width_range)
    lines, pitches = fan_lines(plan, field.shape, phase=phase, narrowest=narrowest, widest=widest,
                               step=fan.FAN_VERTEX_SPACING_RATIO * s.spacing_mm, min_path=s.min_path_mm,
                               shortest=s.line_width_mm, max_width_change=fan.FAN_WIDTH_CHANGE_RATIO * s.spacing_mm,
                               printed=(low, high))
    return lines, [np.clip(p, low, high) for p in pitches]


def slice_layer(field, settings: SliceSettings, *, grid=None, initial_seeds=None, seed_shift=None,
                progress=None, fan_plan="auto", fan_phase: float = 0.0,
                sliver_min_length_mm: float | None = None) -> LayerPaths:
    """One layer as laid out: its polylines (each (n, 2)) and widths ((n,)) in print order, and the bend's
    budget; ``slice_field`` then moves oblique ends past the edge (``end_overshoot``). A radial field at
    variable width is printed as the fan ``fan_plan`` ("auto": ``plan_layer_fan``; None: streamlines),
    turned by ``fan_phase``. ``sliver_min_length_mm`` (an offset layer at constant width): where its
    lines are at least that long in all (the offset fits the shape, ``offset_layer``), the edge
    contours are printed where the lines leave their bands unprinted (``layers.sliver_contours``), and
    a line whose band they print over is left out (``layers.under_slivers``)."""
    _check_field(field)
    s = settings
    if grid is None:
        grid = sample_field(field, cell_mm=s.spacing_mm / GRID_CELLS_PER_SPACING,
                            margin_mm=2.0 * max(s.spacing_mm, s.line_width_mm))
    if isinstance(fan_plan, str):
        fan_plan = plan_layer_fan(field, grid, s)
    if fan_plan is not None:
        lines, widths = _fan_layer(field, s, fan_plan, fan_phase)
        # turned on an offset layer, every ray can miss a sliver that layer 0's fan met
        if lines:
            return _linked_layer(field, s, grid, lines, widths, budget=None, method="radial fan")
    fill = dict(spacing=s.spacing_mm, line_width=s.line_width_mm, min_path=s.min_path_mm,
                termination_ratio=s.termination, insert_ratio=s.insertion,
                edge_max_error_deg=s.edge_max_error_deg, seams=region_seams(field), initial_seeds=initial_seeds,
                seed_shift=seed_shift, gap_ratio=s.gap_extension, edge_stop=s.edge_stop_mm,
                splayed_insert_ratio=s.splayed_insertion, follow_clearance=s.boundary_follow_clearance_mm,
                holes_after_outer=not s.variable_width)
    lines = fill_streamlines(grid, field.shape, progress=progress, contour_whole_band=s.contour_whole_band,
                             contour_reach_ratio=s.contour_reach_ratio, **fill)
    # (variable width only: a constant-width layer follows the constant-width rule, so leaves nothing out;
    # an offset layer prints no contours)
    if s.variable_width and initial_seeds is None:
        printed = dropped_contour_printed_share(grid, field.shape, lines, spacing=s.spacing_mm,
                                                line_width=s.line_width_mm, edge_max_error_deg=s.edge_max_error_deg,
                                                min_path=s.min_path_mm, seams=fill["seams"],
                                                reach_ratio=s.contour_reach_ratio)
        # The lines do not always reach the edge a left-out contour ran along: where they converge on it
        # they stop each other short (fuzz, results file's twenty-first pass: 395 of 5021 random
        # variable-width slices lost over 1 % coverage, one 10.9 %, with 11-78 % of the left-out bands
        # printed; the 10 x 2 mm arc strip prints 95 % of its own). Below CONTOUR_BAND_MIN_PRINTED the
        # contours are put back: the constant-width rule, which the share was measured against.
        if printed is not None and printed < CONTOUR_BAND_MIN_PRINTED:
            lines = fill_streamlines(grid, field.shape, progress=None, contour_whole_band=False,
                                     contour_reach_ratio=CONTOUR_REACH_RATIO, **fill)
    if not lines:
        # the area alone misled where the shape is long but narrower than a line (audit: a 20 x 0.15 mm strip)
        where = (": the shape is nowhere as wide as a line (inset by half a line width, nothing is left)"
                 if field.shape.buffer(-0.5 * s.line_width_mm).is_empty else f" in its {field.shape.area:.3g} mm^2")
        raise ShapeTooSmall(f"shape too small to slice: no path of line_width_mm = {s.line_width_mm} fits{where}")
    # a join may come as close to other lines as a line lengthened to min_path (HARD_RATIO); at the
    # termination distance most joins between lines that stopped short of each other were refused. With
    # variable width, as close as half the narrowest width: the bands narrow to it there and just touch
    # (a line cut in two where its neighbours pinch it, and restarted past the pinch, is joined through
    # it: a swelling S- fold 3.33 x 22.91 mm printed 293 paths, 63 pairs of facing ends; 253 now, at
    # 99.60 / 2.75 % against 99.39 / 2.92 %; over 70 random variable-width slices 9 changed, 2.8 fewer
    # paths on average, coverage and overlap within 0.01 %)
    lines = splice_facing_ends(lines, grid, field.shape, spacing=s.spacing_mm,
                               clearance_mm=splice_clearance_mm(s),
                               on_edge=AT_BOUNDARY_RATIO * s.line_width_mm)
    budget = None
    if s.variable_width:
        lines, widths = variable_widths(lines, grid, spacing=s.spacing_mm, line_width=s.line_width_mm,
                                        width_range=s.width_range)
    else:
        if s.bend_max_turn_deg is None or s.bend_max_turn_deg > 0.0:
            budget = lines_bend_budget_deg(lines, grid, spacing=s.spacing_mm, max_mean_turn_deg=s.bend_max_turn_deg)
            # An offset layer's lines keep half a spacing from the layer below, not a half width from the
            # edge: pulled there too, a 2 mm strip at 0.3 mm spacing printed its odd layer on layer 0
            # (fuzz round 12; the pull was one-sided, the edge distance inexact on one side only)
            lines = bend_lines(lines, grid, spacing=s.spacing_mm, line_width=s.line_width_mm,
                               max_mean_turn_deg=budget, min_path=s.min_path_mm,
                               to_edges=seed_shift is None)
        if sliver_min_length_mm is not None and sum(map(polyline_length, lines)) >= sliver_min_length_mm:
            # after the bend, which would move them off the edge with the lines beside them. Not where the
            # offset does not fit: counted in, the contours kept odd layers of 0.35-0.4 mm strips that
            # repeated layer 0 (100 / 0 %) at 99 / 50-68 % (review). With variable width the lines beside
            # the edge widen into the sliver instead (odd layers of the bench patterns within 0.5 % of
            # layer 0's coverage; a 1 mm strip's 2.6 % under)
            contours = layer_contours(grid, field.shape, spacing=s.spacing_mm, line_width=s.line_width_mm,
                                      edge_max_error_deg=s.edge_max_error_deg, min_path=s.min_path_mm,
                                      seams=fill["seams"], whole_band=s.contour_whole_band,
                                      reach_ratio=s.contour_reach_ratio)
            pieces = sliver_contours(lines, contours, grid, line_width=s.line_width_mm, spacing=s.spacing_mm,
                                     min_path=s.min_path_mm)
            covered = under_slivers(lines, pieces, line_width=s.line_width_mm)
            lines = [line for line, out in zip(lines, covered) if not out] + pieces
        widths = [np.full(len(l), s.line_width_mm) for l in lines]
    return _linked_layer(field, s, grid, lines, widths, budget=budget)


def splice_clearance_mm(s: SliceSettings) -> float:
    """How close a join of two facing line ends may come to other lines (``slice_layer``)."""
    clearance = HARD_RATIO * s.spacing_mm
    if s.variable_width:
        clearance = min(clearance, 0.5 * s.width_range[0] * s.line_width_mm)
    return clearance


def _linked_layer(field, s: SliceSettings, grid, lines, widths, *, budget, method: str = "streamlines"
                  ) -> LayerPaths:
    """The layer's lines joined by links into paths, lengthened to min_path, kept on the shape, and in
    print order."""
    chains, chain_widths = link_paths(lines, grid, link_max_mm=s.link_max_mm,
                                      link_max_error_deg=s.link_max_error_deg,
                                      clearance_mm=s.termination * s.spacing_mm, widths=widths,
                                      edge_half_width=0.5 * s.line_width_mm,
                                      edge_run_max_mm=EDGE_RUN_RATIO * s.spacing_mm,
                                      u_turn_spacing=s.spacing_mm if s.serpentine else None,
                                      on_edge=AT_BOUNDARY_RATIO * s.line_width_mm, shape=field.shape)
    chains = stretch_to_min_path(chains, grid, s.min_path_mm, within=LENGTH_SLACK_RATIO * s.spacing_mm,
                                 on_edge=ON_EDGE_RATIO * s.line_width_mm)
    chains, chain_widths = _clamped(chains, chain_widths, field.shape, grid, line_width=s.line_width_mm,
                                    min_path=s.min_path_mm, within=LENGTH_SLACK_RATIO * s.spacing_mm)
    chains, chain_widths = _without_tiny_steps(chains, chain_widths)
    chains, chain_widths = _on_the_shape(chains, chain_widths, field.shape, grid,
                                         max_detour_mm=FOLLOW_EDGE_MAX_DETOUR_RATIO * s.line_width_mm,
                                         line_width=s.line_width_mm)
    xmin, ymin, _, _ = field.bounds
    order, flipped, _ = order_paths(chains, start=(xmin, ymin))
    out_lines = [chains[p][::-1] if f else chains[p] for p, f in zip(order, flipped)]
    out_widths = [chain_widths[p][::-1] if f else chain_widths[p] for p, f in zip(order, flipped)]
    return LayerPaths(out_lines, out_widths, budget, method)


def _with_ends_past_the_edge(layer: LayerPaths, shape, s: SliceSettings) -> LayerPaths:
    """``layer`` with its paths' oblique ends on the edge moved past it (``ends.overshoot_oblique_ends``,
    ``end_overshoot``); the print order stays (the ends move by at most a line width)."""
    return layer._replace(lines=overshoot_oblique_ends(layer.lines, layer.widths, shape, ratio=s.end_overshoot))


def _min_path_after_clamp(unclamped, clamped, shape, min_path: float, *, within: float, on_edge: float):
    """``clamped`` with each path the clamp took under min_path (from at least min_path) stretched back
    to min_path + ``MIN_PATH_MARGIN`` at its ends farther than ``on_edge`` from the boundary (exactly,
    shapely), clear of the other paths and inside the shape (``stretched_clear_of_others``). The grid's
    distance rounds a concave corner: a line ending in an L's inner corner stood 8 um outside, and the
    clamp brought it back 0.9884 mm long for a min_path of 0.9903 (fuzz round 19, 1 of 4770 slices)."""
    import shapely

    todo = [k for k, (old, new) in enumerate(zip(unclamped, clamped))
            if new is not old and polyline_length(old) >= min_path and polyline_length(new) < min_path]
    if not todo:
        return clamped
    ends = np.array([[line[0], line[-1]] for line in clamped])
    off_edge = (shapely.distance(shape.boundary, shapely.points(ends.reshape(-1, 2))) > on_edge).reshape(-1, 2)
    return stretched_clear_of_others(clamped, min_path + MIN_PATH_MARGIN, within=within + MIN_PATH_MARGIN,
                                     movable=[tuple(row) for row in off_edge.tolist()], candidates=todo,
                                     inside=shape)


def _without_tiny_steps(lines, widths):
    """``lines`` and ``widths`` without the vertices ``kept_vertices`` drops at ``MIN_STEP_MM``: G-code
    coordinates are written to 0.1 um, and a step under a micrometre (unbent lines keep the traced
    partial steps, down to 5e-9 mm) could round to a move that does not move, a blob and an error for
    ``icfprint check`` (review of the eighth pass: 3 of 60 random unbent slices)."""
    kept = [kept_vertices(line, MIN_STEP_MM) for line in lines]
    return [l[k] for l, k in zip(lines, kept)], [w[k] for w, k in zip(widths, kept)]


def _pieces(line, width, runs, min_length):
    """The (points, widths) of one path's vertex ranges ``runs`` ((start, stop) pairs), those shorter
    than ``min_length`` left out (blobs: a split must not print a stub under a line width)."""
    return [(line[lo:hi], width[lo:hi]) for lo, hi in runs
            if hi - lo >= 2 and polyline_length(line[lo:hi]) >= min_length]


def _clamped(chains, widths, shape, grid, *, line_width: float, min_path: float, within: float):
    """``clamp_into_shape``, except where moving a path's outside vertices onto the boundary makes it
    cross another path or itself (ends of neighbouring lines, or both legs of a U-turn, pushed out by the
    bend and snapped together onto the edge: knob fuzz, low termination ratios with serpentine turns):
    there the vertices the clamp moves by more than ``CLAMP_DROP_RATIO`` line widths are dropped
    instead, the path split where they were (vertices a hair outside, a U-turn's, are still clamped);
    if that still crosses, every outside vertex is dropped, which keeps a subset of segments that
    crossed nothing. Pieces under a line width are left out. A path the clamp takes under ``min_path``
    is stretched back first (``_min_path_after_clamp``, by less than ``within`` and ``CLAMP_DROP_RATIO``
    line widths), so the crossing checks see it as it will print."""
    import shapely

    # stretched by at most what the crossing fallback below keeps of a moved vertex
    clamped = _min_path_after_clamp(chains, clamp_into_shape(chains, shape, grid), shape, min_path,
                                    within=min(within, CLAMP_DROP_RATIO * line_width),
                                    on_edge=ON_EDGE_RATIO * line_width)
    # Most clamps are float-level (a line stretched a micrometre past an edge): paths moved by under the
    # G-code's 0.1 um are taken as clamped; the others are checked, exactly (they are few)
    far = {k for k, (new, old) in enumerate(zip(clamped, chains))
           if new is not old and np.abs(new - old).max() > OUTSIDE_TOLERANCE_MM}
    if not far:
        return clamped, widths
    unmoved = [chains[k] if k in far else clamped[k] for k in range(len(chains))]
    kept = revert_new_crossings(unmoved, clamped, exact=True)
    settled = [(kept[k], widths[k]) for k in range(len(chains)) if k not in far or kept[k] is clamped[k]]
    for k in sorted(k for k in far if kept[k] is not clamped[k]):
        line, new = chains[k], clamped[k]
        moved = np.hypot(*(new - line).T)
        partial = _pieces(new, widths[k], valid_runs(moved <= CLAMP_DROP_RATIO * line_width), line_width)
        others = [l for l, _ in settled]
        trial = others + [l for l, _ in partial]
        fresh = range(len(others), len(trial))
        crossing = {p for pair in crossing_pairs(trial) | exact_crossing_pairs(trial, list(fresh)) for p in pair}
        simple = all(shapely.is_simple(shapely.LineString(l)) for l, _ in partial)
        if not simple or crossing & set(fresh):
            inside = shapely.intersects_xy(shape, line[:, 0], line[:, 1])
            partial = _pieces(line, widths[k], valid_runs(inside), line_width)
        settled += partial
    return [l for l, _ in settled], [w for _, w in settled]


def _on_the_shape(chains, widths, shape, grid, *, max_detour_mm: float, line_width: float):
    """``follow_the_edge`` (a detour into a wave of a wavy edge adds up to 0.56 mm at 0.4 mm lines; one
    round a slot deeper than a line width would run along the slot's edges over other lines' ends, and
    is not taken), without tiny steps, and without a detour that makes its path cross another: a detour
    runs along the edge, where other lines end (it passed through a 0.06 mm path's end on a saw-tooth
    edge, review of fuzz round 16); that chain stays straight."""
    followed, followed_widths = follow_the_edge(chains, widths, shape, grid, max_detour_mm=max_detour_mm)
    changed = [k for k in range(len(chains)) if followed[k] is not chains[k]]
    if not changed:
        return chains, widths
    steady = _without_tiny_steps([followed[k] for k in changed], [followed_widths[k] for k in changed])
    for k, line, width in zip(changed, *steady):
        followed[k], followed_widths[k] = line, width
    kept = revert_new_crossings(chains, followed, exact=True)  # detours share boundary vertices
    kept_widths = [followed_widths[k] if kept[k] is followed[k] else widths[k] for k in range(len(chains))]
    return _split_where_outside(kept, kept_widths, shape, grid, min_length=line_width)


def _split_where_outside(chains, widths, shape, grid, *, min_length: float):
    """Paths split at every segment still leaving ``shape`` by more than ``OUTSIDE_TOLERANCE_MM`` (a
    detour put back because it crossed a path, or one too long to take): on a saw-tooth edge such a
    chord cut 0.25 mm of a 0.34 mm line through a valley (knob fuzz). Pieces shorter than
    ``min_length`` (a line width: review, a wavy edge's serpentines came apart into 0.1 mm stubs) are
    left out."""
    import shapely

    cover = shape.buffer(OUTSIDE_TOLERANCE_MM)
    shapely.prepare(cover)
    pieces = []
    for line, width in zip(chains, widths):
        cuts = [k + 1 for k in segments_leaving(line, cover, grid)]  # a cut segment ends one run, starts the next
        pieces += _pieces(line, width, zip([0] + cuts, cuts + [len(line)]), min_length)
    return [l for l, _ in pieces], [w for _, w in pieces]


def offset_layer(field, settings: SliceSettings, grid, even, progress=None, fan_plan="auto"):
    """The odd layers' paths: re-sliced from seeds half a spacing beside the even layer's lines (and with
    every later seed moved to half a spacing from the nearest even line: ``HalfSpacingLock``), or the
    even layer itself where that does not fit (a strip narrower than about two lines has no room for
    the offset: the offset slice failed or printed two 0.15 mm stubs on a 0.25 mm strip). The offset
    layer is kept if it prints at least ``OFFSET_MIN_LENGTH_RATIO`` of the even layer's length. A radial
    field's fan (``fan_centre``) is turned instead, by half its outer level's angle between rays."""
    if isinstance(fan_plan, str):
        fan_plan = plan_layer_fan(field, grid, settings)
    try:
        if fan_plan is not None:  # the fan turned by half its outer rays' angle
            return slice_layer(field, settings, grid=grid, progress=progress, fan_plan=fan_plan, fan_phase=0.5)
        lock = HalfSpacingLock(even.lines, settings.spacing_mm)
        fits = OFFSET_MIN_LENGTH_RATIO * sum(polyline_length(line) for line in even.lines)
        odd = slice_layer(field, settings, grid=grid, initial_seeds=offset_seeds(even.lines, settings.spacing_mm),
                          seed_shift=lock, progress=progress, sliver_min_length_mm=fits)
    except ShapeTooSmall:
        return even
    if sum(polyline_length(line) for line in odd.lines) < fits:
        return even
    return odd


def slice_field(field, settings: SliceSettings, progress=None):
    """Toolpaths for ``settings.layers`` layers of ``field`` (a DirectorField).

    Layer k is printed at z = (k + 1) x layer height. With ``alternate_offset`` the odd layers are
    re-sliced starting half a spacing beside the even layer's lines, so line seams do not stack (unless
    the shape has no room for the offset: ``offset_layer``); even layers repeat layer 0 and odd layers
    repeat layer 1. ``progress(fraction)`` is called as work proceeds.
    """
    if not isinstance(settings, SliceSettings):
        raise ValueError(f"settings must be a SliceSettings, got {type(settings).__name__}")
    _check_field(field)
    from threadpoolctl import threadpool_limits

    # BLAS on one thread: the slicer's vector operations (the bend's conjugate gradients on 30 000
    # unknowns) are too small for OpenBLAS's threads to pay, and on a 2-core machine with the other core
    # busy its threads wait on each other: the 40 x 13 mm S+ fold's first solve took 0.44 s instead of
    # 0.018 s, the whole profiled slice 3.26 s instead of 1.49 s (results file, sixteenth pass)
    with threadpool_limits(limits=1, user_api="blas"):
        return _sliced(field, settings, progress)


def _sliced(field, settings: SliceSettings, progress):
    """``slice_field``'s work, its arguments checked."""
    s = settings
    grid = sample_field(field, cell_mm=s.spacing_mm / GRID_CELLS_PER_SPACING,
                        margin_mm=2.0 * max(s.spacing_mm, s.line_width_mm))
    two = s.alternate_offset and s.layers > 1
    share = 0.5 if two else 1.0

    def sub(offset):
        if progress is None:
            return None
        return lambda f: progress(offset + share * float(f))

    plan = plan_layer_fan(field, grid, s)  # once: the centre's fit reads every inside cell
    even = slice_layer(field, s, grid=grid, progress=sub(0.0), fan_plan=plan)
    odd = even
    if two:
        odd = offset_layer(field, s, grid, even, progress=sub(0.5), fan_plan=plan)
    # oblique ends go past the edge once both layers are laid out: the odd layer's seeds keep to the
    # even layer's lines as laid (moved ends would change the odd layer's whole slice, not its ends)
    even = _with_ends_past_the_edge(even, field.shape, s)
    odd = _with_ends_past_the_edge(odd, field.shape, s) if two else even
    layers = [even if k % 2 == 0 else odd for k in range(s.layers)]
    toolpaths = assemble(layers, layer_height_mm=s.layer_height_mm, angle_function=field.angle)
    if progress is not None:
        progress(1.0)
    return toolpaths


def release_freed_memory() -> None:
    """Give the memory a slice freed back to the system (glibc's ``malloc_trim``; elsewhere nothing), before
    the quality raster (``layer_metrics``).

    The slice frees most of what it allocates, but glibc serves blocks of up to 32 MB from its heap (its
    mmap threshold rises to the largest block freed) and gives the heap back only from the top, and the
    quality raster (a 100 x 100 mm shape's: 20 M pixels, 0.3 GB) comes after it: a 100 mm radial square
    at constant width held 713 MB after its slice with 27 MB of it live, and peaked at 1024 MB in its
    raster; 796 MB (the slice's own peak) with the heap trimmed. Not at the end of the slice itself: the
    next slice in the process then faults its heap in afresh (the 40 x 13 mm fold, sliced seven times:
    median 0.83-1.07 s against 0.80-0.81 s).
    """
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


@functools.cache
def _malloc_trim():
    """glibc's ``malloc_trim`` among the process's symbols, or None (macOS, musl, Windows)."""
    import ctypes

    try:
        trim = ctypes.CDLL(None).malloc_trim
    except (OSError, AttributeError, TypeError):
        return None
    trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int  # int malloc_trim(size_t pad)
    return trim


def raster_line_width(toolpaths, line_width_mm: float | None = None) -> float:
    """The width whose ninth is the quality raster's pixel: ``line_width_mm``, else the median path width."""
    return float(np.median(toolpaths.width_mm)) if line_width_mm is None else float(line_width_mm)


def layer_metrics(toolpaths, field, *, layer: int, line_width_mm: float | None = None,
                  round_ends: bool = False, progress=None) -> dict:
    """coverage, overlap, spill and angle_error_deg of ``layer``'s paths (``quality.raster_metrics``), on
    pixels of ``raster_line_width / 9``; ``round_ends`` paints path ends as Vector Slicer does, and
    ``progress(fraction)`` follows the painting (``quality.paint``)."""
    line_width_mm = raster_line_width(toolpaths, line_width_mm)
    release_freed_memory()
    sel = np.flatnonzero(toolpaths.layer == layer)
    starts = toolpaths.starts
    idx = np.concatenate([np.arange(starts[p], starts[p + 1]) for p in sel])
    sub_starts = np.concatenate([[0], np.cumsum(np.diff(starts)[sel])])
    raster = paint(toolpaths.points[idx], toolpaths.width_mm[idx], sub_starts, field.shape, field.angle,
                   pixel_mm=line_width_mm / PIXELS_PER_LINE, round_ends=round_ends, progress=progress)
    return raster_metrics(raster)


def slice_quality(toolpaths, field, *, layer: int = 0, line_width_mm: float | None = None, progress=None) -> dict:
    """The report's ``slice`` section: counts and lengths over all layers, raster metrics of ``layer``.

    Keys: layers, paths, paths_per_layer, printed_length_mm, travel_length_mm (within layers, between
    consecutive paths), coverage, overlap, spill, angle_error_deg, angle_error_floor_deg (what paths that
    follow the director exactly would score at this width: ``quality.director_error_floor``),
    min_path_mm (shortest path printed); method (how ``layer``'s lines were laid out: "streamlines" or
    "radial fan", when sliced from a field); bend_budget_deg (the mean turn the constant-width bend was
    allowed on ``layer``, when it was bent: unset, ``bend_max_turn_deg`` follows the field).
    The raster uses pixels of ``line_width_mm / 9`` (default: the median path width); ``progress(fraction)``
    follows its painting.
    """
    _check_field(field)
    n_layers = toolpaths.n_layers
    if toolpaths.n_paths == 0:
        raise ValueError("toolpaths has no path")
    if not (isinstance(layer, (int, np.integer)) and 0 <= layer < n_layers):
        raise ValueError(f"layer must be an int in [0, {n_layers - 1}], got {layer!r}")
    width = raster_line_width(toolpaths, line_width_mm)
    lengths = toolpaths.path_lengths()
    paths_per_layer = np.bincount(toolpaths.layer, minlength=n_layers)
    travel = 0.0
    for p in range(toolpaths.n_paths - 1):
        if toolpaths.layer[p] == toolpaths.layer[p + 1]:
            travel += float(np.linalg.norm(toolpaths.points[toolpaths.starts[p + 1]]
                                           - toolpaths.points[toolpaths.starts[p + 1] - 1]))
    metrics = layer_metrics(toolpaths, field, layer=layer, line_width_mm=width, progress=progress)
    budget = toolpaths.bend_budget_deg[layer] if toolpaths.bend_budget_deg else None
    bent = {} if budget is None else {"bend_budget_deg": float(budget)}
    if toolpaths.layer_methods:
        bent["method"] = toolpaths.layer_methods[layer]
    return {
        "layers": int(n_layers),
        "paths": int(toolpaths.n_paths),
        "paths_per_layer": [int(v) for v in paths_per_layer],
        "printed_length_mm": float(lengths.sum()),
        "travel_length_mm": travel,
        "coverage": metrics["coverage"],
        "overlap": metrics["overlap"],
        "spill": metrics["spill"],
        "angle_error_deg": metrics["angle_error_deg"],
        "angle_error_floor_deg": director_error_floor(field.shape, field.angle, line_width_mm=width),
        "min_path_mm": float(lengths.min()),
    } | bent
