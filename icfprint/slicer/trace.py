"""Streamline tracing of a line field (RK2 midpoint), one line at a time, stopped by the boundary, by
other lines or by defects.

Jobard-Lefer filling is sequential by nature (each new line must see every line accepted before it), so
the tracer's step loop is compiled (``kernels``). Everything that is not sequential (seed pre-filtering,
clipping, quality) is vectorised elsewhere.
"""
from __future__ import annotations

import math

import numpy as np

from . import kernels
from .grid import FieldGrid

# A streamline that turns by more than this in one step has met a discontinuity or a defect core.
MAX_TURN_PER_STEP_RAD = math.radians(35.0)
# |(cos 2psi, sin 2psi)| after bilinear interpolation falls towards 0 within a cell of a defect (opposite
# doubled vectors cancel); below this the direction is meaningless and the line stops.
MIN_ORDER = 0.3
# Above this turn of the director within one step, the step is refined fourfold.
FINE_TURN_RAD = math.radians(1.0)
CLOSE_MISS_RATIO = 0.05  # x step: how far beside its seed a loop may pass and still close (see trace)
# A band this little past the boundary still fits: a line half a width from an edge it runs along has
# its band's side on the edge to rounding, and stopped there mid-way (a strip across the director lost
# its first line in two 0.2 mm pieces).
FIT_TOLERANCE_MM = 1e-9


def boundary_inset(grid: FieldGrid, points: np.ndarray, directions: np.ndarray, half_width: float) -> np.ndarray:
    """How far inside the boundary a path end must stay (mm) so that its flat-ended band stays inside.

    A band of half-width h running at angle beta to the inward normal reaches the boundary with a corner
    h |sin beta| beyond its centre line: 0 for a line meeting the edge square on, h for one running along it.
    """
    normal = grid.boundary_normal(points)
    sin_beta = np.abs(normal[..., 0] * directions[..., 1] - normal[..., 1] * directions[..., 0])
    return half_width * sin_beta


def unblocked_tracer(grid: FieldGrid, *, step_mm: float, half_width_mm: float, max_length_mm: float) -> "Tracer":
    """A Tracer that no line blocks (a raster with nothing painted): it stops only at the boundary, a
    defect or its length; callers that continue or lengthen lines check other lines themselves."""
    return Tracer(grid, np.zeros((2, 2), dtype=bool), grid.origin, 1e9, step_mm=step_mm,
                  half_width_mm=half_width_mm, max_length_mm=max_length_mm)


class Tracer:
    """Streamline tracer over a FieldGrid and a boolean 'blocked' raster (cells too close to lines).

    ``blocked`` is read live (a flat view of the caller's array), so lines accepted between two traces
    are seen by the next one. The step loop is compiled (``kernels.trace_streamline``).
    """

    def __init__(self, grid: FieldGrid, blocked: np.ndarray, blocked_origin: tuple[float, float],
                 blocked_cell: float, *, step_mm: float, half_width_mm: float, max_length_mm: float):
        if not blocked.flags.c_contiguous:
            raise ValueError("blocked raster must be C-contiguous")
        # flat views (FieldGrid holds C-contiguous float64 arrays)
        self.c2 = grid.c2.reshape(-1)
        self.s2 = grid.s2.reshape(-1)
        self.sd = grid.signed_distance.reshape(-1)
        nx, ny = grid.shape
        self.geometry = np.array([grid.origin[0], grid.origin[1], 1.0 / grid.cell_mm, nx - 1.000001,
                                  ny - 1.000001, ny, grid.cell_mm])
        self.blocked = blocked.view(np.uint8).reshape(-1)
        self.blocked_geometry = np.array([blocked_origin[0], blocked_origin[1], 1.0 / blocked_cell,
                                          blocked.shape[0], blocked.shape[1]], dtype=float)
        self.half_width = half_width_mm
        max_steps = int(math.ceil(max_length_mm / step_mm))
        self.params = np.array([step_mm, half_width_mm, max_steps * step_mm, math.cos(MAX_TURN_PER_STEP_RAD),
                                math.cos(FINE_TURN_RAD), MIN_ORDER, FIT_TOLERANCE_MM, CLOSE_MISS_RATIO * step_mm])

    def director(self, x, y, hx, hy):
        """Unit director at (x, y) with the sign agreeing with (hx, hy); and the order |doubled vector|."""
        return kernels.director_at(self.c2, self.s2, self.geometry, x, y, hx, hy)

    def clearance(self, x, y, dx, dy):
        """Signed distance to the boundary minus the inset a band in direction (dx, dy) needs there."""
        return kernels.clearance_at(self.sd, self.geometry, self.half_width, x, y, dx, dy)

    def trace(self, x0, y0, hx, hy, *, closure: bool):
        """Points of the streamline from (x0, y0) heading along +-(hx, hy), and why it stopped: one of
        "boundary", "closed" (back on its seed), "line" (too close to an accepted line), "defect", "length".

        RK2 midpoint steps of ``step_mm``; the step shrinks fourfold where the director turns by more than
        ``FINE_TURN_RAD`` within one step (e.g. the arc strip's edge y = 0, where psi'(y) is infinite), so
        that segments stay within a fraction of a degree of the director. A step that turns by more than
        ``MAX_TURN_PER_STEP_RAD`` or meets an order under ``MIN_ORDER`` stops at a defect; a step whose band
        would leave the shape stops on the boundary (interpolated to where the clearance is zero); a step
        onto a blocked cell stops at a line.

        A loop closes when, having turned round (accumulated turn >= 1.5 pi; a hairpin turns by pi), it
        crosses its seed's normal heading the seed's way at most CLOSE_MISS_RATIO x step from the seed: a
        closed streamline comes back to within a micrometre (RK2 drift under 1 um for rings of r =
        0.04-1 mm at 0.1 mm steps), a spiral misses by its pitch (23-140 um at 3 deg). Before, any return
        within 0.75 step after 4 pi half widths closed: a 3 deg spiral closed into a false ring with a
        60 deg seam, a hairpin round a saddle closed, and a ring shorter than that went round two or
        three times first (an azimuthal disk's innermost ring printed thrice).
        """
        if not all(math.isfinite(v) for v in (x0, y0, hx, hy)):
            raise ValueError(f"streamline seed and heading must be finite, got ({x0}, {y0}), ({hx}, {hy})")
        points, reason = kernels.trace_streamline(self.c2, self.s2, self.sd, self.geometry, self.blocked,
                                                  self.blocked_geometry, self.params, float(x0), float(y0),
                                                  float(hx), float(hy), bool(closure))
        return points, kernels.STOP_REASONS[reason]

    def streamline(self, x0, y0, dx, dy):
        """Both halves of the streamline through (x0, y0), joined; the stop reasons (backward, forward)
        (("closed", "closed") for a loop); and the index of the seed in the joined line."""
        forward, why_f = self.trace(x0, y0, dx, dy, closure=True)
        if why_f == "closed":
            return forward, ("closed", "closed"), 0
        backward, why_b = self.trace(x0, y0, -dx, -dy, closure=False)
        return np.vstack([backward[::-1], forward[1:]]), (why_b, why_f), len(backward) - 1
