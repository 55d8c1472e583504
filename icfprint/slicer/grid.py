"""The director field sampled once on a regular grid, so that tracing is array lookups, not shapely calls.

The line field is stored doubled, (cos 2psi, sin 2psi): bilinear interpolation of the doubled vector is
invariant under n -> -n (interpolating psi itself would average +pi/2 and -pi/2 to 0). Outside the shape
the doubled field is extended by its nearest inside value so that interpolation next to the boundary only
mixes inside values. The boundary is a signed distance (mm, > 0 inside) from Euclidean distance
transforms of the inside mask.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from . import kernels


# 30 M cells: about 1.2 GB for the field grid (three float arrays and a mask, 25 bytes a cell) and the
# fill's four occupancy rasters (bool, on cells half as wide: 16 bytes a grid cell); a 100 x 100 mm
# pattern at 0.2 mm spacing needs 4 M.
MAX_CELLS = 3.0e7
# cells: within this distance of the boundary the signed distance is the exact one (shapely); farther out
# the distance transform, off by up to half a cell. The bend and the probes compare distances up to a
# spacing (4 cells) from an edge: at 3 cells a line 0.25 mm from an edge (0.3 mm spacing) read 0.2375
# on one side and 0.2417 on the other, and only one of the two passed the bend's along-the-edge test
# (fuzz round 12). 6.5 covers 1.25 spacings (5 cells, the farthest the probes compare) and the
# interpolation's next cell.
EXACT_BAND_CELLS = 6.5
# x spacing: half the central difference for the director's sideways rotation (``sideways_rotation``)
ROTATION_STEP_RATIO = 0.25


@dataclass(frozen=True, kw_only=True, eq=False)
class FieldGrid:
    origin: tuple[float, float]  # centre of cell [0, 0], mm
    cell_mm: float
    c2: np.ndarray  # (nx, ny) cos 2psi, extended outside
    s2: np.ndarray  # (nx, ny) sin 2psi, extended outside
    inside: np.ndarray  # (nx, ny) bool, cell centre inside the shape
    signed_distance: np.ndarray  # (nx, ny) mm to the boundary, > 0 inside

    def __post_init__(self):
        # the compiled lookups read the four nodes of a cell unchecked: at least one whole cell, and one
        # contiguous float array per field (a 1 x n grid read past its end)
        shape = np.shape(self.c2)
        if len(shape) != 2 or min(shape) < 2:
            raise ValueError(f"FieldGrid needs at least 2 x 2 nodes, got {shape}")
        for name in ("c2", "s2", "signed_distance"):
            value = np.ascontiguousarray(getattr(self, name), dtype=np.float64)
            if value.shape != shape:
                raise ValueError(f"FieldGrid.{name} has shape {value.shape}, c2 has {shape}")
            object.__setattr__(self, name, value)

    @property
    def shape(self) -> tuple[int, int]:
        return self.c2.shape

    def _bilinear(self, arrays, points):
        points = np.asarray(points, dtype=float)
        flat_points = np.ascontiguousarray(points.reshape(-1, 2))
        nx, ny = self.shape
        return [kernels.bilinear(a.reshape(-1), self.origin[0], self.origin[1], self.cell_mm, nx, ny,
                                 flat_points).reshape(points.shape[:-1]) for a in arrays]

    def doubled(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Interpolated (cos 2psi, sin 2psi) at points (..., 2) (not normalised: small near a defect)."""
        a, b = self._bilinear((self.c2, self.s2), points)
        return a, b

    def director(self, points: np.ndarray) -> np.ndarray:
        """Unit director (..., 2) at points, one representative of n / -n."""
        a, b = self.doubled(points)
        psi = 0.5 * np.arctan2(b, a)
        return np.stack([np.cos(psi), np.sin(psi)], axis=-1)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance to the boundary (mm, > 0 inside) at points (...,)."""
        (d,) = self._bilinear((self.signed_distance,), points)
        return d

    def edge_bracket(self, points: np.ndarray, directions: np.ndarray, lo, hi, *, halvings: int):
        """Bisection for where ``points + t directions`` leaves the shape, t in [lo, hi] per point (lo
        inside, hi not, on the signed distance): the bracket (lo, hi) after ``halvings`` halvings."""
        lo = np.array(lo, dtype=float)
        hi = np.array(hi, dtype=float)
        for _ in range(halvings):
            mid = 0.5 * (lo + hi)
            inside = self.distance(points + mid[:, None] * directions) > 0.0
            lo = np.where(inside, mid, lo)
            hi = np.where(inside, hi, mid)
        return lo, hi

    def boundary_normal(self, points: np.ndarray) -> np.ndarray:
        """Unit inward normal of the boundary (gradient of the signed distance) at points (..., 2)."""
        h = 0.5 * self.cell_mm
        ex = np.array([h, 0.0])
        ey = np.array([0.0, h])
        gx = self.distance(points + ex) - self.distance(points - ex)
        gy = self.distance(points + ey) - self.distance(points - ey)
        norm = np.hypot(gx, gy)
        norm = np.where(norm > 0.0, norm, 1.0)
        return np.stack([gx / norm, gy / norm], axis=-1)


def sideways_rotation(grid: FieldGrid, points: np.ndarray, normals: np.ndarray, step: float) -> np.ndarray:
    """g = d psi / d n (rad/mm): how fast the director turns going along ``normals`` from ``points``
    (central difference of the headless angle over +-``step``), capped at 1 / step."""
    a1, b1 = grid.doubled(points + step * normals)
    a0, b0 = grid.doubled(points - step * normals)
    turn = 0.5 * np.arctan2(b1 * a0 - a1 * b0, a1 * a0 + b1 * b0)  # the doubled angles' difference, halved
    return np.clip(turn / (2.0 * step), -1.0 / step, 1.0 / step)


def sample_field(field, *, cell_mm: float, margin_mm: float) -> FieldGrid:
    """Sample ``field`` (a DirectorField) on cells of ``cell_mm`` covering its bounds plus ``margin_mm``.

    Raises ValueError if the field gives NaN or infinite angles inside its own shape (e.g. a grid pattern
    with NaN pixels), because no path can follow an undefined director.
    """
    if not (np.isfinite(cell_mm) and cell_mm > 0):
        raise ValueError(f"cell_mm must be > 0, got {cell_mm!r}")
    xmin, ymin, xmax, ymax = field.bounds
    if not all(np.isfinite(v) for v in (xmin, ymin, xmax, ymax)):
        raise ValueError("shape bounds must be finite")
    x0, y0 = xmin - margin_mm, ymin - margin_mm
    cells = ((xmax + margin_mm - x0) / cell_mm + 1) * ((ymax + margin_mm - y0) / cell_mm + 1)
    if cells > MAX_CELLS:
        raise ValueError(f"shape {xmax - xmin:.4g} x {ymax - ymin:.4g} mm at slice.spacing_mm / 4 = {cell_mm:.3g} "
                         f"mm needs {cells:.3g} grid cells (limit {MAX_CELLS:.0e}): use a larger slice.spacing_mm "
                         "or a smaller shape")
    nx = int(np.ceil((xmax + margin_mm - x0) / cell_mm)) + 1
    ny = int(np.ceil((ymax + margin_mm - y0) / cell_mm)) + 1
    xs = x0 + cell_mm * np.arange(nx)
    ys = y0 + cell_mm * np.arange(ny)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    import shapely

    shape = field.shape
    inside = shapely.contains_xy(shape, gx.ravel(), gy.ravel()).reshape(gx.shape)
    psi = np.full(gx.shape, np.nan)
    if inside.any():
        psi[inside] = field.angle(gx[inside], gy[inside])
    bad = inside & ~np.isfinite(psi)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise ValueError(f"field angle is not finite inside the shape, e.g. at ({xs[i]:.4g}, {ys[j]:.4g}) mm; "
                         "a grid pattern must have finite theta at every masked pixel")
    if not inside.any():
        raise ValueError(f"shape is smaller than the sampling cell ({cell_mm:.3g} mm = slice.spacing_mm / 4): "
                         "nothing to slice")
    c2 = np.where(inside, np.cos(2 * psi), 0.0)
    s2 = np.where(inside, np.sin(2 * psi), 0.0)
    # Extend outside by the nearest inside value (indices of the nearest inside cell); the same transform
    # gives the distance outside.
    d_out, (ii, jj) = ndimage.distance_transform_edt(~inside, return_indices=True)
    d_out *= cell_mm
    c2 = c2[ii, jj]
    s2 = s2[ii, jj]
    # Distance from a cell centre to the nearest centre on the other side is about distance to the boundary
    # plus half a cell; subtract it so the zero level sits on the boundary.
    d_in = ndimage.distance_transform_edt(inside) * cell_mm
    signed = np.where(inside, d_in - 0.5 * cell_mm, -(d_out - 0.5 * cell_mm))
    # The transform is only good to half a cell; near the boundary (where paths end) use the exact
    # distance to the polygon boundary instead.
    band = np.abs(signed) < EXACT_BAND_CELLS * cell_mm
    exact = shapely.distance(shape.boundary, shapely.points(gx[band], gy[band]))
    signed[band] = np.where(inside[band], exact, -exact)
    return FieldGrid(origin=(float(x0), float(y0)), cell_mm=float(cell_mm), c2=c2, s2=s2, inside=inside,
                     signed_distance=signed)
