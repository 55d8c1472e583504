"""Streamline tracing of a line field (RK2 midpoint), one line at a time, stopped by the boundary, by
other lines or by defects.

Jobard-Lefer filling is sequential by nature (each new line must see every line accepted before it), so
the tracer is a tight scalar loop over flat memoryviews of the sampled field: about a microsecond per
lookup, no per-step numpy call overhead. Everything that is not sequential (painting accepted lines,
seed pre-filtering, clipping, quality) is vectorised elsewhere.
"""
from __future__ import annotations

import math

import numpy as np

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
    """Scalar streamline tracer over a FieldGrid and a boolean 'blocked' raster (cells too close to lines).

    ``blocked`` is read live (a memoryview of the caller's array), so lines accepted between two traces
    are seen by the next one.
    """

    def __init__(self, grid: FieldGrid, blocked: np.ndarray, blocked_origin: tuple[float, float],
                 blocked_cell: float, *, step_mm: float, half_width_mm: float, max_length_mm: float):
        if not blocked.flags.c_contiguous:
            raise ValueError("blocked raster must be C-contiguous")
        self.c2 = memoryview(np.ascontiguousarray(grid.c2, dtype=np.float64).ravel())
        self.s2 = memoryview(np.ascontiguousarray(grid.s2, dtype=np.float64).ravel())
        self.sd = memoryview(np.ascontiguousarray(grid.signed_distance, dtype=np.float64).ravel())
        self.nx, self.ny = grid.shape
        self.ox, self.oy = grid.origin
        self.inv_h = 1.0 / grid.cell_mm
        self.h = grid.cell_mm
        self.blocked = memoryview(blocked.view(np.uint8).ravel())
        self.bnx, self.bny = blocked.shape
        self.box, self.boy = blocked_origin
        self.inv_hb = 1.0 / blocked_cell
        self.step = step_mm
        self.half_width = half_width_mm
        self.max_steps = int(math.ceil(max_length_mm / step_mm))
        self.cos_turn = math.cos(MAX_TURN_PER_STEP_RAD)

    def _cell(self, x, y):
        fx = (x - self.ox) * self.inv_h
        fy = (y - self.oy) * self.inv_h
        if fx < 0.0:
            fx = 0.0
        elif fx > self.nx - 1.000001:
            fx = self.nx - 1.000001
        if fy < 0.0:
            fy = 0.0
        elif fy > self.ny - 1.000001:
            fy = self.ny - 1.000001
        i = int(fx)
        j = int(fy)
        return i * self.ny + j, fx - i, fy - j

    def director(self, x, y, hx, hy):
        """Unit director at (x, y) with the sign agreeing with (hx, hy); and the order |doubled vector|."""
        k, tx, ty = self._cell(x, y)
        ny = self.ny
        w00 = (1.0 - tx) * (1.0 - ty)
        w10 = tx * (1.0 - ty)
        w01 = (1.0 - tx) * ty
        w11 = tx * ty
        c2, s2 = self.c2, self.s2
        a = c2[k] * w00 + c2[k + ny] * w10 + c2[k + 1] * w01 + c2[k + ny + 1] * w11
        b = s2[k] * w00 + s2[k + ny] * w10 + s2[k + 1] * w01 + s2[k + ny + 1] * w11
        m = math.hypot(a, b)
        if m == 0.0:
            return hx, hy, 0.0
        a /= m
        # psi = atan2(b, a) / 2 without trig: cos psi = sqrt((1 + cos 2psi)/2), sign of sin psi = sign of sin 2psi
        dx = math.sqrt(max(0.0, 0.5 * (1.0 + a)))
        dy = math.sqrt(max(0.0, 0.5 * (1.0 - a)))
        if b < 0.0:
            dy = -dy
        if dx * hx + dy * hy < 0.0:
            dx, dy = -dx, -dy
        return dx, dy, m

    def distance(self, x, y):
        k, tx, ty = self._cell(x, y)
        ny = self.ny
        sd = self.sd
        return (sd[k] * (1.0 - tx) * (1.0 - ty) + sd[k + ny] * tx * (1.0 - ty)
                + sd[k + 1] * (1.0 - tx) * ty + sd[k + ny + 1] * tx * ty)

    def clearance(self, x, y, dx, dy):
        """Signed distance to the boundary minus the inset a band in direction (dx, dy) needs there."""
        d = self.distance(x, y)
        if d >= self.half_width:
            return d - self.half_width  # never negative, and cheap: the exact inset does not matter here
        e = 0.5 * self.h
        gx = self.distance(x + e, y) - self.distance(x - e, y)
        gy = self.distance(x, y + e) - self.distance(x, y - e)
        g = math.hypot(gx, gy)
        if g == 0.0:
            return d
        return d - self.half_width * abs(gx * dy - gy * dx) / g

    def is_blocked(self, x, y):
        i = int((x - self.box) * self.inv_hb + 0.5)
        j = int((y - self.boy) * self.inv_hb + 0.5)
        if i < 0 or j < 0 or i >= self.bnx or j >= self.bny:
            return True
        return self.blocked[i * self.bny + j] != 0

    def trace(self, x0, y0, hx, hy, *, closure: bool):
        """Points of the streamline from (x0, y0) heading along +-(hx, hy), and why it stopped: one of
        "boundary", "closed" (back on its seed), "line" (too close to an accepted line), "defect", "length".

        The step shrinks fourfold where the director turns by more than ``FINE_TURN_RAD`` within one
        step (e.g. the arc strip's edge y = 0, where psi'(y) is infinite), so that segments stay within a
        fraction of a degree of the director.

        This is the hot loop of the slicer: the bilinear lookups of ``director`` and ``distance`` are
        inlined over local variables (a Python function call costs as much as the arithmetic).
        """
        step = self.step
        cos_turn = self.cos_turn
        cos_fine = math.cos(FINE_TURN_RAD)
        c2, s2, sd, blocked = self.c2, self.s2, self.sd, self.blocked
        nx1, ny1 = self.nx - 1.000001, self.ny - 1.000001
        ny = self.ny
        ox, oy, inv_h = self.ox, self.oy, self.inv_h
        box, boy, inv_hb, bnx, bny = self.box, self.boy, self.inv_hb, self.bnx, self.bny
        half_width = self.half_width
        sqrt, hypot = math.sqrt, math.hypot

        def field(x, y, rx, ry):
            # bilinear (cos 2psi, sin 2psi) -> unit director aligned with (rx, ry), and the order |.|
            fx = (x - ox) * inv_h
            fy = (y - oy) * inv_h
            fx = 0.0 if fx < 0.0 else (nx1 if fx > nx1 else fx)
            fy = 0.0 if fy < 0.0 else (ny1 if fy > ny1 else fy)
            i = int(fx)
            j = int(fy)
            tx = fx - i
            ty = fy - j
            k = i * ny + j
            w00 = (1.0 - tx) * (1.0 - ty)
            w10 = tx * (1.0 - ty)
            w01 = (1.0 - tx) * ty
            w11 = tx * ty
            a = c2[k] * w00 + c2[k + ny] * w10 + c2[k + 1] * w01 + c2[k + ny + 1] * w11
            b = s2[k] * w00 + s2[k + ny] * w10 + s2[k + 1] * w01 + s2[k + ny + 1] * w11
            m = hypot(a, b)
            if m == 0.0:
                return rx, ry, 0.0
            a /= m
            u = 0.5 * (1.0 + a)  # a conditional, not max(): a builtin call per lookup is measurable here
            v = 0.5 * (1.0 - a)
            dx = sqrt(u if u > 0.0 else 0.0)
            dy = sqrt(v if v > 0.0 else 0.0)
            if b < 0.0:
                dy = -dy
            if dx * rx + dy * ry < 0.0:
                return -dx, -dy, m
            return dx, dy, m

        def dist(x, y):
            fx = (x - ox) * inv_h
            fy = (y - oy) * inv_h
            fx = 0.0 if fx < 0.0 else (nx1 if fx > nx1 else fx)
            fy = 0.0 if fy < 0.0 else (ny1 if fy > ny1 else fy)
            i = int(fx)
            j = int(fy)
            tx = fx - i
            ty = fy - j
            k = i * ny + j
            return (sd[k] * (1.0 - tx) * (1.0 - ty) + sd[k + ny] * tx * (1.0 - ty)
                    + sd[k + 1] * (1.0 - tx) * ty + sd[k + ny + 1] * tx * ty)

        def clear(x, y, dx, dy):
            d = dist(x, y)
            if d >= half_width:
                return d - half_width
            return self.clearance(x, y, dx, dy)

        xs = [x0]
        ys = [y0]
        x, y = x0, y0
        g_p = self.clearance(x, y, hx, hy)
        # A loop closes when, having turned round (accumulated turn >= 1.5 pi; a hairpin turns by pi), it
        # crosses its seed's normal heading the seed's way at most CLOSE_MISS_RATIO x step from the seed: a
        # closed streamline comes back to within a micrometre (RK2 drift under 1 um for rings of r =
        # 0.04-1 mm at 0.1 mm steps), a spiral misses by its pitch (23-140 um at 3 deg). Before, any return
        # within 0.75 step after 4 pi half widths closed: a 3 deg spiral closed into a false ring with a
        # 60 deg seam, a hairpin round a saddle closed, and a ring shorter than that went round two or
        # three times first (an azimuthal disk's innermost ring printed thrice).
        seed_x, seed_y = hx, hy
        turned = 0.0
        miss = CLOSE_MISS_RATIO * step
        reason = "length"
        travelled = 0.0
        max_length = self.max_steps * step
        while travelled < max_length:
            k1x, k1y, _ = field(x, y, hx, hy)
            h = step
            k2x, k2y, order = field(x + 0.5 * h * k1x, y + 0.5 * h * k1y, k1x, k1y)
            if k1x * k2x + k1y * k2y < cos_fine:
                h = 0.25 * step
                k2x, k2y, order = field(x + 0.5 * h * k1x, y + 0.5 * h * k1y, k1x, k1y)
            if order < MIN_ORDER or k2x * hx + k2y * hy < cos_turn:
                reason = "defect"
                break
            qx = x + h * k2x
            qy = y + h * k2y
            g_q = clear(qx, qy, k2x, k2y)
            if g_q < -FIT_TOLERANCE_MM:
                t = g_p / (g_p - g_q) if g_p > g_q else 0.0
                if t > 1e-9:
                    xs.append(x + t * (qx - x))
                    ys.append(y + t * (qy - y))
                reason = "boundary"
                break
            bi = int((qx - box) * inv_hb + 0.5)
            bj = int((qy - boy) * inv_hb + 0.5)
            if bi < 0 or bj < 0 or bi >= bnx or bj >= bny or blocked[bi * bny + bj]:
                reason = "line"
                break
            travelled += h
            if closure:
                turned += math.atan2(hx * k2y - hy * k2x, hx * k2x + hy * k2y)
                if abs(turned) >= 1.5 * math.pi:
                    along_p = (x - x0) * seed_x + (y - y0) * seed_y
                    along_q = (qx - x0) * seed_x + (qy - y0) * seed_y
                    if along_p < 0.0 <= along_q:
                        t = along_p / (along_p - along_q)  # where the step crosses the seed's normal
                        if math.hypot(x + t * (qx - x) - x0, y + t * (qy - y) - y0) <= miss:
                            xs.append(x0)
                            ys.append(y0)
                            return np.column_stack([xs, ys]), "closed"
            xs.append(qx)
            ys.append(qy)
            x, y, hx, hy, g_p = qx, qy, k2x, k2y, g_q
        return np.column_stack([xs, ys]), reason

    def streamline(self, x0, y0, dx, dy):
        """Both halves of the streamline through (x0, y0), joined; the stop reasons (backward, forward)
        (("closed", "closed") for a loop); and the index of the seed in the joined line."""
        forward, why_f = self.trace(x0, y0, dx, dy, closure=True)
        if why_f == "closed":
            return forward, ("closed", "closed"), 0
        backward, why_b = self.trace(x0, y0, -dx, -dy, closure=False)
        return np.vstack([backward[::-1], forward[1:]]), (why_b, why_f), len(backward) - 1
