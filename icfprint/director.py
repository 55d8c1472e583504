"""Director patterns: a planar LCE director field n(x, y) = (cos psi, sin psi), a LINE field (n == -n).

A :class:`DirectorField` is a tuple of :class:`DirectorRegion` s, each a polygon in the reference frame
(mm) with a vectorised angle function psi(x, y). Regions may touch (a fold's seam); where they do, the
first region wins. Angles are always reported wrapped to (-pi/2, pi/2], because n and -n are the same
director: nothing downstream may depend on which of the two representatives a pattern used.

Frames (DESIGN.md): ``arc_strip`` is the rectangle (0, 0)-(L, w); ``uniform`` takes any shape (``rect``
puts its corner at (0, 0)); disks are centred on (0, 0) unless told otherwise.

Grid patterns (``from_grid``, ``load_npz``, ``load_vector_slicer``) interpolate the line field, not the
angle: bilinear interpolation of (cos 2 theta, sin 2 theta) between pixel centres, then
psi = 1/2 atan2. Interpolating theta itself would average +pi/2 - eps and -pi/2 + eps (the same
director) to 0, the perpendicular one.
"""
from __future__ import annotations

import codecs
import contextlib
import functools
import io
import math
import os
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.ndimage
import shapely
import shapely.affinity
from shapely.geometry import MultiPolygon, Point, Polygon

AngleFunction = Callable[[np.ndarray, np.ndarray], np.ndarray]

# Polygon quality of disks: 4*64 = 256 vertices; the area deficit is ~ (2 pi / 256)^2 / 6 ~ 1e-4 relative,
# far below a printed line width for any printable disk.
DISK_QUAD_SEGMENTS = 64


def wrap_line_angle(psi: np.ndarray) -> np.ndarray:
    """Wrap a line-field angle to the half-open interval (-pi/2, pi/2] (psi and psi + pi are one director)."""
    psi = np.asarray(psi, dtype=float)
    wrapped = 0.5 * np.pi - np.mod(0.5 * np.pi - psi, np.pi)
    # np.mod can round up to exactly pi for tiny negative arguments; that would give -pi/2, the excluded end.
    return np.where(wrapped <= -0.5 * np.pi, wrapped + np.pi, wrapped)


def _as_polygons(shape, *, what: str) -> tuple[Polygon, ...]:
    """Validate a planar shape and split it into its polygon parts (a region is one Polygon)."""
    if isinstance(shape, Polygon):
        parts = (shape,)
    elif isinstance(shape, MultiPolygon):
        parts = tuple(shape.geoms)
    else:
        raise ValueError(f"{what} must be a shapely Polygon or MultiPolygon, got {type(shape).__name__}")
    if shape.is_empty or not parts:
        raise ValueError(f"{what} is empty")
    if not shape.is_valid:
        raise ValueError(f"{what} is not a valid polygon: {shapely.is_valid_reason(shape)}")
    if shape.area <= 0.0:
        raise ValueError(f"{what} has zero area")
    return parts


def boundary_rings(shape):
    """Every boundary ring (shapely LinearRing) of a Polygon or MultiPolygon: each part's exterior, then
    its holes; empty parts have none."""
    for part in getattr(shape, "geoms", [shape]):
        if not part.is_empty:
            yield part.exterior
            yield from part.interiors


@dataclass(frozen=True, kw_only=True, eq=False)
class DirectorRegion:
    polygon: Polygon  # reference frame, mm (may have holes)
    angle: AngleFunction  # psi(x, y) in radians, vectorised over 1-D arrays; a LINE field (n == -n)
    label: str
    # Optional fast point-in-region test covers(x, y) -> bool array that must agree with the closed polygon
    # (constructors of pixel grids supply one); None uses shapely on the polygon.
    covers: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
    _prepared: Polygon = field(init=False, repr=False)
    _bounds: tuple[float, float, float, float] = field(init=False, repr=False)
    _is_box: bool = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.polygon, Polygon):
            raise ValueError(f"DirectorRegion.polygon must be a shapely Polygon, got {type(self.polygon).__name__}")
        _as_polygons(self.polygon, what=f"region {self.label!r} polygon")
        if not callable(self.angle):
            raise ValueError(f"DirectorRegion.angle of {self.label!r} must be callable psi(x, y)")
        if not isinstance(self.label, str):
            raise ValueError("DirectorRegion.label must be a str")
        if self.covers is not None and not callable(self.covers):
            raise ValueError(f"DirectorRegion.covers of {self.label!r} must be callable or None")
        # Prepare a private copy: prepared geometries make point-in-polygon tests indexed, and preparing the
        # caller's polygon would modify their object.
        prepared = shapely.from_wkb(shapely.to_wkb(self.polygon))
        shapely.prepare(prepared)
        object.__setattr__(self, "_prepared", prepared)
        bounds = tuple(float(v) for v in self.polygon.bounds)
        object.__setattr__(self, "_bounds", bounds)
        # axis-aligned rectangles (strips, folds) need only the bounding-box test
        box_area = (bounds[2] - bounds[0]) * (bounds[3] - bounds[1])
        is_box = not self.polygon.interiors and abs(self.polygon.area - box_area) <= 1e-12 * box_area
        object.__setattr__(self, "_is_box", bool(is_box))

    def covers_xy(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """True where (x, y) lies in the closed polygon (boundary included)."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        if self._is_box:
            xmin, ymin, xmax, ymax = self._bounds
            return (x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)
        if self.covers is not None:
            return np.asarray(self.covers(x, y), dtype=bool)
        return shapely.intersects_xy(self._prepared, x, y)


@dataclass(frozen=True, kw_only=True, eq=False)
class DirectorField:
    regions: tuple[DirectorRegion, ...]
    name: str
    _shape: object = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.regions, tuple) or not self.regions:
            raise ValueError("DirectorField.regions must be a non-empty tuple of DirectorRegion")
        for region in self.regions:
            if not isinstance(region, DirectorRegion):
                raise ValueError(f"DirectorField.regions must hold DirectorRegion, got {type(region).__name__}")
        object.__setattr__(self, "_shape", shapely.union_all([r.polygon for r in self.regions]))

    @property
    def shape(self):
        """Union of the region polygons (Polygon or MultiPolygon), reference frame, mm."""
        return self._shape

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the pattern in mm."""
        return tuple(float(v) for v in self._shape.bounds)

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(r.label for r in self.regions)

    def _locate(self, x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, ...]]:
        """Flattened x, y, the first covering region's index (-1 outside) and the broadcast shape."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        xf, yf = x.ravel(), y.ravel()
        index = np.full(xf.shape, -1, dtype=int)
        for k, region in enumerate(self.regions):
            xmin, ymin, xmax, ymax = region._bounds
            todo = np.flatnonzero((index < 0) & (xf >= xmin) & (xf <= xmax) & (yf >= ymin) & (yf <= ymax))
            if todo.size:
                hit = region.covers_xy(xf[todo], yf[todo])
                index[todo[hit]] = k
        return xf, yf, index, x.shape

    def region_index(self, x, y) -> np.ndarray:
        """Index of the first region covering each point (boundary included), -1 outside every region."""
        _, _, index, shape = self._locate(x, y)
        return index.reshape(shape)

    def angle(self, x, y) -> np.ndarray:
        """Director angle psi(x, y) wrapped to (-pi/2, pi/2]; NaN outside every region (broadcasts x, y)."""
        xf, yf, index, shape = self._locate(x, y)
        psi = np.full(xf.shape, np.nan)
        if len(self.regions) == 1:
            sel = np.flatnonzero(index == 0)
            if sel.size == xf.size:  # all inside: skip the gather/scatter
                psi = _region_angles(self.regions[0], xf, yf)
                return wrap_line_angle(psi).reshape(shape)
        for k, region in enumerate(self.regions):
            sel = np.flatnonzero(index == k)
            if sel.size:
                psi[sel] = _region_angles(region, xf[sel], yf[sel])
        return wrap_line_angle(psi).reshape(shape)

    def director(self, x, y) -> np.ndarray:
        """Unit director (cos psi, sin psi), shape x.shape + (2,); NaN outside every region."""
        psi = self.angle(x, y)
        return np.stack([np.cos(psi), np.sin(psi)], axis=-1)

    def subfield(self, *labels: str) -> "DirectorField":
        """The field restricted to the regions with the given labels (in this field's order)."""
        unknown = [lab for lab in labels if lab not in self.labels]
        if unknown or not labels:
            raise ValueError(f"labels must be among {list(self.labels)}, got {list(labels)}")
        keep = tuple(r for r in self.regions if r.label in labels)
        return DirectorField(regions=keep, name=f"{self.name}[{','.join(labels)}]")


def _region_angles(region: "DirectorRegion", x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The region's angle function at flat points x, y: one angle per point (a constant broadcasts)."""
    psi = np.asarray(region.angle(x, y), dtype=float)
    if psi.size == x.size:
        return psi.reshape(x.shape)
    if psi.size == 1:
        return np.full(x.shape, float(psi.reshape(())))
    raise ValueError(f"the angle function of region {region.label!r} must return one angle per point "
                     f"(an array like x, or a number), got shape {psi.shape} for {x.size} points")


def _regions_from_shape(shape, angle: AngleFunction, label: str, *, what: str) -> tuple[DirectorRegion, ...]:
    """One region per polygon part of shape, all sharing the angle function."""
    parts = _as_polygons(shape, what=what)
    if len(parts) == 1:
        return (DirectorRegion(polygon=parts[0], angle=angle, label=label),)
    return tuple(DirectorRegion(polygon=p, angle=angle, label=f"{label}[{k}]") for k, p in enumerate(parts))


def positive_number(value, name: str) -> float:
    """``value`` as a float, or a ValueError naming ``name`` unless it is a finite number > 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return value


def _check_point(value, name: str) -> tuple[float, float]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair of finite numbers (x, y) in mm, got {value!r}") from None
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a pair of finite numbers (x, y) in mm, got {value!r}")
    return float(arr[0]), float(arr[1])


# ---------------------------------------------------------------------------------------------- shapes
def rect(*, size_mm, corner_mm=(0.0, 0.0)) -> Polygon:
    """Axis-aligned rectangle of size (sx, sy) with its lower-left corner at corner_mm."""
    sx, sy = _check_point(size_mm, "size_mm")
    positive_number(sx, "size_mm[0]")
    positive_number(sy, "size_mm[1]")
    cx, cy = _check_point(corner_mm, "corner_mm")
    return shapely.box(cx, cy, cx + sx, cy + sy)


def disk(*, radius_mm, centre_mm=(0.0, 0.0)) -> Polygon:
    """Disk as a 256-gon inscribed in the circle of radius radius_mm."""
    r = positive_number(radius_mm, "radius_mm")
    cx, cy = _check_point(centre_mm, "centre_mm")
    return Point(cx, cy).buffer(r, quad_segs=DISK_QUAD_SEGMENTS)


def polygon(*, points_mm, holes_mm=()) -> Polygon:
    """Polygon from its exterior ring [[x, y], ...] and optional hole rings."""
    try:
        outer = np.asarray(points_mm, dtype=float)
        holes = [np.asarray(h, dtype=float) for h in holes_mm]
    except (TypeError, ValueError):
        raise ValueError("points_mm and holes_mm must be lists of [x, y] pairs in mm") from None
    if outer.ndim != 2 or outer.shape[1] != 2 or len(outer) < 3 or not np.all(np.isfinite(outer)):
        raise ValueError("points_mm must be at least 3 finite [x, y] pairs")
    for k, h in enumerate(holes):
        if h.ndim != 2 or h.shape[1] != 2 or len(h) < 3 or not np.all(np.isfinite(h)):
            raise ValueError(f"holes_mm[{k}] must be at least 3 finite [x, y] pairs")
    poly = Polygon(outer, holes)
    _as_polygons(poly, what="polygon(points_mm, holes_mm)")
    return poly


# ------------------------------------------------------------------------------------ analytic fields
def arc_strip_angle(y: np.ndarray, width_mm: float) -> np.ndarray:
    """S22: psi(y) = 1/2 arccos(2y/w - 1); director perpendicular to y = 0 (outer edge), parallel to y = w."""
    u = np.clip(2.0 * np.asarray(y, dtype=float) / width_mm - 1.0, -1.0, 1.0)  # rounding at the edges
    return 0.5 * np.arccos(u)


def arc_strip(*, length_mm, width_mm) -> DirectorField:
    """The arc strip (S22) on the rectangle (0, 0)-(L, w): actuates into a flat annular sector (K = 0)."""
    length = positive_number(length_mm, "length_mm")
    width = positive_number(width_mm, "width_mm")

    def angle(x, y):
        return arc_strip_angle(y, width)

    region = DirectorRegion(polygon=shapely.box(0.0, 0.0, length, width), angle=angle, label="arc_strip")
    return DirectorField(regions=(region,), name="arc_strip")


def uniform(*, shape, angle_rad) -> DirectorField:
    """Uniform director at angle_rad (radians from x) over shape."""
    if isinstance(angle_rad, bool) or not isinstance(angle_rad, (int, float, np.floating, np.integer)) \
            or not math.isfinite(float(angle_rad)):
        raise ValueError(f"angle_rad must be a finite number (radians), got {angle_rad!r}")
    value = float(angle_rad)

    def angle(x, y):
        return np.full(np.shape(x), value)

    return DirectorField(regions=_regions_from_shape(shape, angle, "uniform", what="uniform shape"), name="uniform")


def radial(*, shape, centre_mm=(0.0, 0.0)) -> DirectorField:
    """Radial director psi = atan2(y - cy, x - cx) (a +1 defect at the centre; psi = 0 at the centre itself)."""
    cx, cy = _check_point(centre_mm, "centre_mm")

    def angle(x, y):
        return np.arctan2(np.asarray(y) - cy, np.asarray(x) - cx)

    return DirectorField(regions=_regions_from_shape(shape, angle, "radial", what="radial shape"), name="radial")


def azimuthal(*, shape, centre_mm=(0.0, 0.0)) -> DirectorField:
    """Azimuthal (circumferential) director psi = atan2(y - cy, x - cx) + pi/2 (a +1 defect at the centre)."""
    cx, cy = _check_point(centre_mm, "centre_mm")

    def angle(x, y):
        return np.arctan2(np.asarray(y) - cy, np.asarray(x) - cx) + 0.5 * np.pi

    return DirectorField(regions=_regions_from_shape(shape, angle, "azimuthal", what="azimuthal shape"),
                         name="azimuthal")


def rigid_transform(field: DirectorField, *, angle_rad=0.0, offset_mm=(0.0, 0.0)) -> DirectorField:
    """The pattern rotated by angle_rad about (0, 0), then translated by offset_mm (a rigid motion).

    Region polygons move with the pattern and every director turns by angle_rad, so physics and toolpaths
    of the moved pattern are the moved originals (the invariance tests of the slicer and predictor use it).
    """
    if isinstance(angle_rad, bool) or not isinstance(angle_rad, (int, float, np.floating, np.integer)) \
            or not math.isfinite(float(angle_rad)):
        raise ValueError(f"angle_rad must be a finite number (radians), got {angle_rad!r}")
    if not isinstance(field, DirectorField):
        raise ValueError(f"field must be a DirectorField, got {type(field).__name__}")
    rot = float(angle_rad)
    ox, oy = _check_point(offset_mm, "offset_mm")
    c, s = math.cos(rot), math.sin(rot)

    def back(x, y):
        # inverse motion: untranslate, then rotate by -angle
        dx, dy = np.asarray(x, dtype=float) - ox, np.asarray(y, dtype=float) - oy
        return c * dx + s * dy, -s * dx + c * dy

    def moved(region: DirectorRegion) -> DirectorRegion:
        def angle(x, y):
            return np.asarray(region.angle(*back(x, y)), dtype=float) + rot

        def covers(x, y):
            return region.covers_xy(*back(x, y))

        polygon_moved = shapely.affinity.translate(shapely.affinity.rotate(region.polygon, rot, origin=(0.0, 0.0),
                                                                           use_radians=True), ox, oy)
        # keep the original's exact containment (pixel masks, boxes) rather than the rounded moved polygon's
        return DirectorRegion(polygon=polygon_moved, angle=angle, label=region.label, covers=covers)

    return DirectorField(regions=tuple(moved(r) for r in field.regions), name=field.name)


# --------------------------------------------------------------------------------------- grid fields
def _mask_polygon(mask: np.ndarray, pixel: float, origin: tuple[float, float]):
    """Union of the mask's pixel squares; pixel [i, j] is centred at origin + (i, j) * pixel."""
    boxes = []
    ox, oy = origin
    for i in range(mask.shape[0]):
        # runs of consecutive True along j turn a column of pixels into one rectangle (far fewer boxes)
        row = np.concatenate([[False], mask[i], [False]])
        edges = np.flatnonzero(np.diff(row.astype(np.int8)))
        for j0, j1 in zip(edges[::2], edges[1::2]):
            boxes.append(shapely.box(ox + (i - 0.5) * pixel, oy + (j0 - 0.5) * pixel,
                                     ox + (i + 0.5) * pixel, oy + (j1 - 0.5) * pixel))
    union = shapely.union_all(boxes)
    # merge collinear vertices left over from the run rectangles
    return shapely.simplify(union, 0.0) if not union.is_empty else union


def grid_line_field_interpolator(theta: np.ndarray, mask: np.ndarray, pixel_mm: float,
                                 origin_mm: tuple[float, float]) -> AngleFunction:
    """psi(x, y) from pixel angles by bilinear interpolation of (cos 2 theta, sin 2 theta).

    Only pixels inside the mask contribute (their bilinear weights are renormalised implicitly by atan2),
    so values near the shape's edge never mix in the meaningless theta of outside pixels. Outside the
    lattice of pixel centres the interpolant is clamped to the nearest edge pixels.
    """
    nx, ny = theta.shape
    # outside the mask theta means nothing and may be anything (1e308 overflowed 2 theta with warnings)
    inside = np.where(mask, theta, 0.0)
    c2 = np.where(mask, np.cos(2.0 * inside), 0.0)
    s2 = np.where(mask, np.sin(2.0 * inside), 0.0)
    weight_mask = mask.astype(float)
    ox, oy = origin_mm

    def angle(x, y):
        fx = np.clip((np.asarray(x, dtype=float) - ox) / pixel_mm, 0.0, nx - 1.0)
        fy = np.clip((np.asarray(y, dtype=float) - oy) / pixel_mm, 0.0, ny - 1.0)
        i0 = np.minimum(np.floor(fx).astype(int), max(nx - 2, 0))
        j0 = np.minimum(np.floor(fy).astype(int), max(ny - 2, 0))
        i1 = np.minimum(i0 + 1, nx - 1)
        j1 = np.minimum(j0 + 1, ny - 1)
        tx, ty = fx - i0, fy - j0
        cx = np.zeros_like(fx)
        cy = np.zeros_like(fx)
        total = np.zeros_like(fx)
        for ii, jj, w in ((i0, j0, (1 - tx) * (1 - ty)), (i1, j0, tx * (1 - ty)),
                          (i0, j1, (1 - tx) * ty), (i1, j1, tx * ty)):
            cx += w * c2[ii, jj]
            cy += w * s2[ii, jj]
            total += w * weight_mask[ii, jj]
        psi = 0.5 * np.arctan2(cy, cx)
        return np.where(total > 0.0, psi, np.nan)

    return angle


MAX_GRID_ANGLE_RAD = 1.0e6  # |theta| of a grid pixel: beyond this, float64 keeps under 1e-10 rad of it


def from_grid(*, theta, mask, pixel_mm, origin_mm, name: str = "grid") -> DirectorField:
    """Director field from pixel angles theta (nx, ny), axis 0 = x; pixel [i, j] centred at origin + (i, j)*pixel.

    The region is the union of the mask's pixel squares (one region per connected part).
    """
    theta = np.asarray(theta)
    if theta.dtype.kind not in "iuf":  # a complex theta lost its imaginary part with a warning on stderr
        raise ValueError(f"theta must be real angles in radians, got {theta.dtype} values")
    theta = theta.astype(float)
    mask = np.asarray(mask)
    if theta.ndim != 2:
        raise ValueError(f"theta must be a 2-D array (nx, ny), got shape {theta.shape}")
    if mask.shape != theta.shape:
        raise ValueError(f"mask shape {mask.shape} must equal theta shape {theta.shape}")
    if mask.dtype != bool:
        if not np.all(np.isin(mask, (0, 1))):
            raise ValueError("mask must be boolean (or 0/1)")
        mask = mask.astype(bool)
    if not mask.any():
        raise ValueError("mask has no pixel inside the pattern")
    if not np.all(np.isfinite(theta[mask])):
        bad = np.argwhere(mask & ~np.isfinite(theta))[0]
        raise ValueError(f"theta must be finite inside the mask; pixel {tuple(int(v) for v in bad)} is not")
    # 2 theta overflowed cos and sin at 1e308 (numpy warnings, then "not finite" for a finite input), and
    # far below that an angle in radians has lost its meaning: a director is an angle modulo pi
    if np.any(np.abs(theta[mask]) > MAX_GRID_ANGLE_RAD):
        bad = np.argwhere(mask & (np.abs(theta) > MAX_GRID_ANGLE_RAD))[0]
        raise ValueError(f"theta must be an angle in radians within +-{MAX_GRID_ANGLE_RAD:g} inside the mask; "
                         f"pixel {tuple(int(v) for v in bad)} is {theta[tuple(bad)]:g}")
    pixel = positive_number(pixel_mm, "pixel_mm")
    if not 1e-4 <= pixel <= 100.0:  # 0.1 µm .. 10 cm: beyond that a grid is no print pattern
        raise ValueError(f"pixel_mm must be in [1e-4, 100] mm, got {pixel!r}")
    origin = _check_point(origin_mm, "origin_mm")
    shape = _mask_polygon(mask, pixel, origin)
    interp = grid_line_field_interpolator(theta, mask, pixel, origin)
    parts = _as_polygons(shape, what=f"{name} mask")
    # polygon parts of a union of pixel squares are the 4-connected pixel components
    components, _ = scipy.ndimage.label(mask)
    regions = []
    for k, part in enumerate(parts):
        # an interior point of the part lies in (or on an inner edge of) pixels of its component only
        rep = part.representative_point()
        fx, fy = (rep.x - origin[0]) / pixel + 0.5, (rep.y - origin[1]) / pixel + 0.5
        candidates = [components[i, j] for i in {math.floor(fx), math.ceil(fx) - 1}
                      for j in {math.floor(fy), math.ceil(fy) - 1}
                      if 0 <= i < mask.shape[0] and 0 <= j < mask.shape[1]]
        covers = functools.partial(_grid_covers, components, pixel, origin, int(max(candidates)))
        regions.append(DirectorRegion(polygon=part, angle=interp, covers=covers,
                                      label=name if len(parts) == 1 else f"{name}[{k}]"))
    return DirectorField(regions=tuple(regions), name=name)


def _pixel_lookup(components: np.ndarray, x: np.ndarray, y: np.ndarray, pixel: float, origin: tuple[float, float],
                  component) -> np.ndarray:
    """True where a closed pixel square of the given component contains (x, y) (component broadcasts)."""
    nx, ny = components.shape
    fx = (x - origin[0]) / pixel + 0.5  # pixel i covers fx in [i, i + 1]
    fy = (y - origin[1]) / pixel + 0.5
    hit = np.zeros(np.broadcast_shapes(np.shape(component), fx.shape), dtype=bool)
    # a point on a pixel edge (up to 1e-9 pixel: the rounding of (x - origin)/pixel) belongs to both neighbours
    ex, ey = np.round(fx), np.round(fy)
    on_x, on_y = np.abs(fx - ex) < 1e-9, np.abs(fy - ey) < 1e-9
    for i in (np.where(on_x, ex - 1, np.floor(fx)), np.where(on_x, ex, np.floor(fx))):
        for j in (np.where(on_y, ey - 1, np.floor(fy)), np.where(on_y, ey, np.floor(fy))):
            ok = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
            ii = np.where(ok, i, 0).astype(int)
            jj = np.where(ok, j, 0).astype(int)
            hit |= ok & (components[ii, jj] == component)
    return hit


def _grid_covers(components, pixel, origin, component, x, y):
    return _pixel_lookup(components, np.asarray(x, dtype=float), np.asarray(y, dtype=float), pixel, origin, component)


def load_npz(path) -> DirectorField:
    """Grid pattern from an .npz with keys theta (radians, (nx, ny), axis 0 = x), mask, pixel_mm, origin_mm."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        # (a device such as /dev/zero exists but is no file: "does not exist" misled)
        what = "is not a regular file" if os.path.exists(path) else "does not exist"
        raise ValueError(f"grid file {path!r} {what}: give an .npz file or a Vector Slicer pattern folder")
    with open(path, "rb") as f:
        magic = f.read(4)
    # An .npz is a zip archive. numpy takes anything else for a pickle, and a text file was reported as
    # "pickled (object) data ... allow_pickle=" (fuzz round 12).
    if magic not in (b"PK\x03\x04", b"PK\x05\x06"):  # (the second: an empty archive, numpy.savez())
        raise ValueError(f"grid file {path!r} is not an .npz archive (a zip of arrays, as numpy.savez writes)")
    try:
        data = np.load(path, allow_pickle=False)
    except Exception as exc:  # numpy raises several types for corrupt files
        raise ValueError(f"grid file {path!r} is not a readable .npz: {exc}") from None
    with data:
        missing = [k for k in ("theta", "mask", "pixel_mm", "origin_mm") if k not in data.files]
        if missing:
            raise ValueError(f"grid file {path!r} lacks key(s) {missing}; needs theta, mask, pixel_mm, origin_mm")
        theta, mask = data["theta"], data["mask"]
        pixel, origin = data["pixel_mm"], data["origin_mm"]
    if np.shape(pixel) not in ((), (1,)):
        raise ValueError(f"grid file {path!r}: key pixel_mm must be a scalar, got shape {np.shape(pixel)}")
    # float() took True as 1 mm and the text "0.1" as 0.1 mm
    for key, value in (("pixel_mm", pixel), ("origin_mm", origin)):
        if np.asarray(value).dtype.kind not in "iuf":
            raise ValueError(f"grid file {path!r}: key {key} must hold numbers (mm), got {np.asarray(value).dtype} values")
    try:
        return from_grid(theta=theta, mask=mask, pixel_mm=float(np.ravel(pixel)[0]), origin_mm=origin,
                         name=os.path.splitext(os.path.basename(path))[0])
    except ValueError as exc:
        raise ValueError(f"grid file {path!r}: {exc}") from None


@contextlib.contextmanager
def _text_file(path: str):
    """A pattern text file's lines: UTF-8 with or without a byte-order mark (spreadsheets write one); any
    other encoding is bad input that names the file and the line (a decode error named neither)."""
    with open(path, "rb") as handle:
        raw = handle.read()
    body = raw[3:] if raw.startswith(codecs.BOM_UTF8) else raw
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = body.count(b"\n", 0, exc.start) + 1
        raise ValueError(f"{path!r} line {line} is not UTF-8 text ({exc.reason})") from None
    yield io.StringIO(text, newline=None)  # universal newlines, as text-mode open() reads


def _read_csv_matrix(path: str) -> np.ndarray:
    if not os.path.isfile(path):
        raise ValueError(f"pattern file {path!r} does not exist")
    rows = []
    with _text_file(path) as handle:
        for lineno, line in enumerate(handle, start=1):
            if not line.strip():
                continue
            try:
                rows.append([float(v) for v in line.replace(";", ",").split(",") if v.strip() != ""])
            except ValueError:
                raise ValueError(f"{path!r} line {lineno}: not a comma-separated list of numbers") from None
            if len(rows[-1]) != len(rows[0]):
                raise ValueError(f"{path!r} line {lineno}: {len(rows[-1])} columns, expected {len(rows[0])}")
    if not rows or not rows[0]:
        raise ValueError(f"{path!r} is empty")
    return np.array(rows, dtype=float)


def _read_config(path: str) -> dict[str, str]:
    if not os.path.isfile(path):
        raise ValueError(f"pattern file {path!r} does not exist (needed for PrintRadius)")
    config = {}
    with _text_file(path) as handle:
        for line in handle:
            parts = line.split(None, 1)
            if len(parts) == 2 and not parts[0].startswith("#"):
                config[parts[0]] = parts[1].strip()
    return config


def load_vector_slicer(folder, *, line_width_mm) -> DirectorField:
    """Pattern folder in Vector Slicer's format: shape.csv, theta_field.csv (or xField.csv + yField.csv), config.txt.

    Matrices have row index = x, column index = y. The pixel size is line_width_mm / (2 PrintRadius).
    The field is translated so that the lowest masked pixel centres on each axis sit at x = 0 and y = 0
    (Vector Slicer files carry no physical origin; the sample's grid starts one pixel before the shape).
    """
    folder = os.fspath(folder)
    width = positive_number(line_width_mm, "line_width_mm")
    if not os.path.isdir(folder):
        raise ValueError(f"pattern folder {folder!r} does not exist")
    config_path = os.path.join(folder, "config.txt")
    config = _read_config(config_path)
    if "PrintRadius" not in config:
        raise ValueError(f"{config_path!r} lacks the key PrintRadius")
    try:
        print_radius = float(config["PrintRadius"])
    except ValueError:
        raise ValueError(f"{config_path!r}: PrintRadius must be a number, got {config['PrintRadius']!r}") from None
    # pixel = line width / (2 PrintRadius): 0.5 keeps a pixel no wider than a line, 1000 makes it 1/2000
    # of one (0.1 um at 0.2 mm lines), finer than any printer places a line. NaN fails the test too.
    if not 0.5 <= print_radius <= 1000:
        raise ValueError(f"{config_path!r}: PrintRadius must be in [0.5, 1000] pixels, got {print_radius}")
    shape_path = os.path.join(folder, "shape.csv")
    mask_values = _read_csv_matrix(shape_path)
    if not np.all(np.isin(mask_values, (0.0, 1.0))):
        raise ValueError(f"{shape_path!r} must hold only 0 and 1")
    theta_path = os.path.join(folder, "theta_field.csv")
    if os.path.isfile(theta_path):
        theta = _read_csv_matrix(theta_path)
        sources = [theta_path]
    else:
        xs_path, ys_path = os.path.join(folder, "xField.csv"), os.path.join(folder, "yField.csv")
        if not (os.path.isfile(xs_path) and os.path.isfile(ys_path)):
            raise ValueError(f"pattern folder {folder!r} needs theta_field.csv or xField.csv + yField.csv")
        xs, ys = _read_csv_matrix(xs_path), _read_csv_matrix(ys_path)
        if xs.shape != ys.shape:
            raise ValueError(f"{ys_path!r} shape {ys.shape} differs from {xs_path!r} shape {xs.shape}")
        theta = np.arctan2(ys, xs)
        sources = [xs_path, ys_path]
    if theta.shape != mask_values.shape:
        raise ValueError(f"{sources[0]!r} shape {theta.shape} differs from {shape_path!r} shape {mask_values.shape}")
    mask = mask_values.astype(bool)
    if not mask.any():
        raise ValueError(f"{shape_path!r} has no pixel inside the pattern")
    # each file that holds a non-finite value inside the shape, named (arctan2 of an inf is finite, and a
    # NaN in yField was blamed on xField: review)
    for values, path in ([(theta, theta_path)] if len(sources) == 1 else [(xs, xs_path), (ys, ys_path)]):
        if not np.all(np.isfinite(values[mask])):
            raise ValueError(f"{path!r} has non-finite {'angles' if len(sources) == 1 else 'values'} inside the shape")
    if len(sources) == 2:
        # arctan2(0, 0) is 0: a zero vector, which has no direction, printed as a director along x
        # (audit: all-zero fields sliced without a word)
        zero = mask & (xs == 0.0) & (ys == 0.0)
        if zero.any():
            i, j = (int(v) for v in np.argwhere(zero)[0])
            raise ValueError(f"{xs_path!r} and {ys_path!r} are both 0 at {int(zero.sum())} pixels inside the shape "
                             f"(the first at row {i}, column {j}): a zero vector has no director")
    pixel = width / (2.0 * print_radius)
    i_first = int(np.flatnonzero(mask.any(axis=1))[0])
    j_first = int(np.flatnonzero(mask.any(axis=0))[0])
    try:
        return from_grid(theta=theta, mask=mask, pixel_mm=pixel, origin_mm=(-i_first * pixel, -j_first * pixel),
                         name=os.path.basename(os.path.normpath(folder)))
    except ValueError as exc:  # (the angle range, the pixel size: the file they come from named, as above)
        raise ValueError(f"{sources[0]!r}: {exc}") from None
