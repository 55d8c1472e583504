"""Intrinsically curved fold templates (S+, S−, A+, A−) and the metric compatibility of stitched seams.

Frames (DESIGN.md): the seam runs along x from (0, 0) to (L, 0); strip 1 occupies 0 < y < w1 and strip 2
−w2 < y < 0. Strip 1 of S+/A+ puts its outer edge (director ⊥ seam) on the seam,
ψ1 = ½ arccos(2y/w1 − 1); strip 1 of S−/A− its inner edge (director ∥ seam), ψ1 = ½ arccos(1 − 2y/w1).
Strip 2 of S± is the mirror image of strip 1 in the seam, ψ2(x, y) = −ψ1(x, −y); strip 2 of A+ is
uniform ψ = π/2 and of A− uniform ψ = 0 (S4 text; PHYSICS.md, "Fold types").

κ_g,i is the geodesic curvature of the actuated seam seen from flank i, positive when the seam is that
flank's outer (convex) edge (the S23 convention): (κ_out, κ_out) for S+, (κ_in, κ_in) for S−,
(κ_out, 0) for A+, (κ_in, 0) for A−; the closed forms live in :mod:`icfprint.metric`.

A stitch is metric-compatible when the seam has the same actuated length seen from both sides:
∫ sqrt(λ∥² cos²φ + λ⊥² sin²φ) ds with φ the director angle to the seam just inside each region.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString

from . import metric
from .director import DirectorField, DirectorRegion, positive_number
from .materials import Material

FOLD_TYPES = ("S+", "S-", "A+", "A-")

# Relative seam-length mismatch below which a stitch counts as compatible. The templates (and any stitch
# whose director is continuous across the seam or mirrored by it) agree to rounding, ~1e-16 per quadrature
# node, so 1e-9 passes them with a wide margin on any seam length while a real incompatibility is
# orders of magnitude larger (outer-to-inner edge: |λ⊥ − λ∥|/λ⊥ ~ 0.6 for the thermal ink). Grid-imported
# patterns carry interpolation error ~ (pixel/feature)²; pass a looser tolerance for them.
DEFAULT_STITCH_TOLERANCE = 1e-9

# Gauss-Legendre nodes per seam piece; pieces are at most max_spacing_mm long. Director fields that are
# smooth along the seam converge spectrally per piece; constant-director seams are exact.
_GAUSS_NODES = 8


@dataclass(frozen=True, kw_only=True, eq=False)
class StitchCheck:
    compatible: bool  # mismatch <= tolerance
    mismatch: float  # |L_a − L_b| / max(L_a, L_b)
    length_a_mm: float  # actuated seam length seen from field_a
    length_b_mm: float  # actuated seam length seen from field_b
    reference_length_mm: float  # seam length in the reference (printed) state
    tolerance: float


@dataclass(frozen=True, kw_only=True, eq=False)
class FoldGeometry:
    fold_type: str  # "S+" | "S-" | "A+" | "A-"
    field: DirectorField  # two regions, labels "strip1", "strip2"
    widths_ref_mm: tuple[float, float]  # reference (printed) widths of strip 1 and strip 2
    length_mm: float  # reference seam length
    kappa_g: tuple[float, float]  # actuated geodesic curvature of the seam seen from flank 1 and flank 2 (1/mm)
    widths_mm: tuple[float, float]  # actuated flank widths (w̃ for arc strips, λ∥ w2 (A+) or λ⊥ w2 (A−))
    thickness_mm: float  # layers × layer_height × lambda_thick (actuated)
    seam_length_mm: float  # actuated seam length
    concentrated_kappa_g: float  # kappa_g1 + kappa_g2
    compatible: bool
    seam_mismatch: float  # relative length difference of the seam seen from the two sides
    # provenance (optional so that other modules' tests can build a FoldGeometry by hand)
    material: Material | None = None
    layers: int | None = None
    layer_height_mm: float | None = None

    @property
    def seam(self) -> LineString:
        """The seam in the reference frame: (0, 0) to (length_mm, 0)."""
        return LineString([(0.0, 0.0), (self.length_mm, 0.0)])


# ------------------------------------------------------------------------------------- validation
def _check_material(material) -> Material:
    if not isinstance(material, Material):
        raise ValueError(f"material must be an icfprint.materials.Material, got {type(material).__name__}")
    return material


# ------------------------------------------------------------------------------------- seams
def _seam_nodes(seam: LineString, max_spacing_mm: float | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes along a polyline: points (n, 2), unit tangents (n, 2), weights (n,) in mm."""
    coords = np.asarray(seam.coords, dtype=float)[:, :2]
    seg = np.diff(coords, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    keep = seg_len > 0.0
    coords0, seg, seg_len = coords[:-1][keep], seg[keep], seg_len[keep]
    spacing = max_spacing_mm if max_spacing_mm is not None else seg_len.sum() / 64.0
    pieces = np.maximum(1, np.ceil(seg_len / spacing).astype(int))
    t_gl, w_gl = np.polynomial.legendre.leggauss(_GAUSS_NODES)
    t_gl, w_gl = 0.5 * (t_gl + 1.0), 0.5 * w_gl  # on [0, 1]
    points, tangents, weights = [], [], []
    for p0, d, length, n in zip(coords0, seg, seg_len, pieces):
        frac = ((np.arange(n)[:, None] + t_gl[None, :]) / n).ravel()
        points.append(p0[None, :] + frac[:, None] * d[None, :])
        tangents.append(np.broadcast_to(d / length, (frac.size, 2)))
        weights.append(np.tile(w_gl, n) * (length / n))
    return np.concatenate(points), np.concatenate(tangents), np.concatenate(weights)


def _check_seam(seam) -> LineString:
    if not isinstance(seam, LineString):
        raise ValueError(f"seam must be a shapely LineString, got {type(seam).__name__}")
    if seam.is_empty or seam.length <= 0.0 or not np.all(np.isfinite(np.asarray(seam.coords))):
        raise ValueError("seam must be a non-empty LineString of positive, finite length")
    return seam


def _seam_angles(field: DirectorField, points: np.ndarray, probe_mm: float, which: str) -> np.ndarray:
    """Director angle of field at seam points, taken from the region that owns each point.

    The point itself is used when a region covers it (the seam on a region's boundary: the region's own
    angle function there is the limit from inside). Seam points that miss the polygon by less than probe_mm
    (boundaries that are only approximately straight, e.g. a pixel union or a polygonised disk) use the
    nearest region's angle function at the point.
    """
    x, y = points[:, 0], points[:, 1]
    index = field.region_index(x, y)
    missing = np.flatnonzero(index < 0)
    if missing.size:
        pts = shapely.points(points[missing])
        dist = np.stack([shapely.distance(r.polygon, pts) for r in field.regions])  # (regions, n)
        nearest = np.argmin(dist, axis=0)
        if np.any(dist[nearest, np.arange(missing.size)] > probe_mm):
            far = missing[np.argmax(dist.min(axis=0))]
            raise ValueError(f"seam point ({x[far]:.6g}, {y[far]:.6g}) mm is farther than probe_mm = {probe_mm:g} "
                             f"from {which} ({field.name!r}); the seam must run along its boundary")
        index = index.copy()
        index[missing] = nearest
    psi = np.full(x.shape, np.nan)
    for k, region in enumerate(field.regions):
        sel = np.flatnonzero(index == k)
        if sel.size:
            psi[sel] = np.asarray(region.angle(x[sel], y[sel]), dtype=float).reshape(sel.shape)
    if not np.all(np.isfinite(psi)):
        raise ValueError(f"{which} ({field.name!r}) gives a non-finite director angle on the seam")
    return psi


def seam_stretch(field: DirectorField, seam: LineString, material: Material, *, probe_mm: float = 1e-6,
                 max_spacing_mm: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Actuated stretch of the seam seen from one field, at Gauss-Legendre nodes along the seam.

    Returns (points (n, 2) mm, stretch (n,) = sqrt(λ∥² cos²φ + λ⊥² sin²φ) with φ the director angle to
    the seam tangent, weights (n,) mm), so that sum(stretch * weights) is the actuated seam length.
    """
    _check_seam(seam)
    _check_material(material)
    probe_mm = positive_number(probe_mm, "probe_mm")
    if max_spacing_mm is not None:
        max_spacing_mm = positive_number(max_spacing_mm, "max_spacing_mm")
    if not isinstance(field, DirectorField):
        raise ValueError(f"field must be a DirectorField, got {type(field).__name__}")
    points, tangents, weights = _seam_nodes(seam, max_spacing_mm)
    psi = _seam_angles(field, points, probe_mm, "field")
    phi = psi - np.arctan2(tangents[:, 1], tangents[:, 0])
    stretch = metric.line_stretch(phi, lambda_par=material.lambda_par, lambda_perp=material.lambda_perp)
    return points, stretch, weights


def seam_actuated_length(field: DirectorField, seam: LineString, material: Material, *, probe_mm: float = 1e-6,
                         max_spacing_mm: float | None = None) -> float:
    """Actuated length of the seam seen from field: ∫ sqrt(λ∥² cos²φ + λ⊥² sin²φ) ds (mm)."""
    _, stretch, weights = seam_stretch(field, seam, material, probe_mm=probe_mm, max_spacing_mm=max_spacing_mm)
    return float(np.sum(stretch * weights))


def check_stitch(field_a: DirectorField, field_b: DirectorField, seam: LineString, material: Material, *,
                 allow_incompatible: bool = False, tolerance: float = DEFAULT_STITCH_TOLERANCE,
                 probe_mm: float = 1e-6, max_spacing_mm: float | None = None) -> StitchCheck:
    """Metric compatibility of stitching field_a to field_b along seam (a LineString on both boundaries).

    The seam's actuated length is computed from each side (director just inside each field); the relative
    mismatch |L_a − L_b| / max(L_a, L_b) must be <= tolerance. An incompatible stitch (e.g. the outer edge
    of one arc strip on the inner edge of another: lengths λ⊥ L vs λ∥ L) raises ValueError stating the
    mismatch, unless allow_incompatible=True, when the record says compatible=False.
    """
    tolerance = positive_number(tolerance, "tolerance")
    if not isinstance(field_b, DirectorField):
        raise ValueError(f"field_b must be a DirectorField, got {type(field_b).__name__}")
    length_a = seam_actuated_length(field_a, seam, material, probe_mm=probe_mm, max_spacing_mm=max_spacing_mm)
    _, stretch_b, weights_b = seam_stretch(field_b, seam, material, probe_mm=probe_mm,
                                           max_spacing_mm=max_spacing_mm)
    length_b = float(np.sum(stretch_b * weights_b))
    mismatch = abs(length_a - length_b) / max(length_a, length_b)
    compatible = bool(mismatch <= tolerance)
    if not compatible and not allow_incompatible:
        raise ValueError(f"incompatible stitch: the seam's actuated length is {length_a:.6g} mm seen from "
                         f"{field_a.name!r} but {length_b:.6g} mm from {field_b.name!r} (relative mismatch "
                         f"{mismatch:.3g} > tolerance {tolerance:g}); pass allow_incompatible=True to accept it")
    return StitchCheck(compatible=compatible, mismatch=float(mismatch), length_a_mm=length_a, length_b_mm=length_b,
                       reference_length_mm=float(seam.length), tolerance=tolerance)


# ------------------------------------------------------------------------------------- templates
def _fold_field(fold_type: str, w1: float, w2: float, length: float) -> DirectorField:
    outer_on_seam = fold_type in ("S+", "A+")

    def psi1(x, y):
        # S22 with the outer edge (u = −1) or the inner edge (u = +1) on the seam y = 0
        u = 2.0 * np.asarray(y, dtype=float) / w1 - 1.0
        return 0.5 * np.arccos(np.clip(u if outer_on_seam else -u, -1.0, 1.0))

    if fold_type in ("S+", "S-"):
        def psi2(x, y):
            return -psi1(x, -np.asarray(y, dtype=float))  # mirror image in the seam
    else:
        straight = 0.5 * np.pi if fold_type == "A+" else 0.0

        def psi2(x, y):
            return np.full(np.shape(y), straight)

    strip1 = DirectorRegion(polygon=shapely.box(0.0, 0.0, length, w1), angle=psi1, label="strip1")
    strip2 = DirectorRegion(polygon=shapely.box(0.0, -w2, length, 0.0), angle=psi2, label="strip2")
    return DirectorField(regions=(strip1, strip2), name=f"fold {fold_type}")


def fold_closed_forms(*, fold_type: str, lambda_par, lambda_perp, width_mm, straight_width_mm=None):
    """(κ_g1, κ_g2, actuated width 1, actuated width 2) of a fold type, broadcast over design arrays.

    The table of PHYSICS.md "Fold types" with the S23 closed forms: S+ (κ_out, κ_out), S− (κ_in, κ_in),
    A+ (κ_out, 0), A− (κ_in, 0); arc-strip widths w̃ = 2w λ∥λ⊥/(λ∥ + λ⊥), straight strip λ∥ w2 (A+: director
    across the strip) or λ⊥ w2 (A−: director along the seam). straight_width_mm defaults to width_mm and
    is ignored by S±. For sweeps (e.g. 10⁶ designs) without building director fields.
    """
    if fold_type not in FOLD_TYPES:
        raise ValueError(f"fold_type must be one of {', '.join(FOLD_TYPES)}; got {fold_type!r}")
    ll = np.asarray(lambda_par, dtype=float)
    lp = np.asarray(lambda_perp, dtype=float)
    w1 = np.asarray(width_mm, dtype=float)
    w2 = w1 if straight_width_mm is None else np.asarray(straight_width_mm, dtype=float)
    if not (np.all(np.isfinite(w2)) and np.all(w2 > 0)):
        raise ValueError("straight_width_mm must be finite and > 0 (all elements)")
    positive = fold_type.endswith("+")
    edge = metric.arc_strip_kappa_outer if positive else metric.arc_strip_kappa_inner
    k1 = edge(lambda_par=ll, lambda_perp=lp, width=w1)
    arc_width = metric.arc_strip_actuated_width(lambda_par=ll, lambda_perp=lp, width=w1)
    if fold_type.startswith("S"):
        return k1, k1, arc_width, arc_width
    straight = (ll if positive else lp) * w2
    return k1, np.zeros_like(k1), arc_width, straight + 0.0 * arc_width


def fold_template(*, fold_type, width_mm, length_mm, material, layers, layer_height_mm,
                  straight_width_mm=None) -> FoldGeometry:
    """The director pattern and actuated geometry of a homogeneous ICF of the given type.

    width_mm: reference width of each arc strip; straight_width_mm (A± only, default width_mm): reference
    width of the straight strip. The four templates are checked for compatibility with check_stitch
    (director continuous across the seam or mirrored by it).
    """
    if fold_type not in FOLD_TYPES:
        raise ValueError(f"fold_type must be one of {', '.join(FOLD_TYPES)}; got {fold_type!r}")
    w1 = positive_number(width_mm, "width_mm")
    length = positive_number(length_mm, "length_mm")
    height = positive_number(layer_height_mm, "layer_height_mm")
    if isinstance(layers, bool) or not isinstance(layers, (int, np.integer)) or layers < 1:
        raise ValueError(f"layers must be an integer >= 1, got {layers!r}")
    material = _check_material(material)
    if fold_type in ("S+", "S-"):
        if straight_width_mm is not None:
            raise ValueError(f"straight_width_mm applies to A+ and A- folds only, not {fold_type}")
        w2 = w1
    else:
        w2 = w1 if straight_width_mm is None else positive_number(straight_width_mm, "straight_width_mm")

    k1, k2, a1, a2 = fold_closed_forms(fold_type=fold_type, lambda_par=material.lambda_par,
                                       lambda_perp=material.lambda_perp, width_mm=w1, straight_width_mm=w2)
    kappa_g = (float(k1), float(k2))
    widths = (float(a1), float(a2))

    field = _fold_field(fold_type, w1, w2, length)
    seam = LineString([(0.0, 0.0), (length, 0.0)])
    stitch = check_stitch(field.subfield("strip1"), field.subfield("strip2"), seam, material, allow_incompatible=True)
    return FoldGeometry(
        fold_type=fold_type, field=field, widths_ref_mm=(w1, w2), length_mm=length,
        kappa_g=kappa_g, widths_mm=widths, thickness_mm=int(layers) * height * material.lambda_thick,
        seam_length_mm=max(stitch.length_a_mm, stitch.length_b_mm),
        concentrated_kappa_g=kappa_g[0] + kappa_g[1], compatible=stitch.compatible,
        seam_mismatch=stitch.mismatch, material=material, layers=int(layers), layer_height_mm=height)


def fold_report(fold: FoldGeometry) -> dict:
    """The report's ``fold`` section (DESIGN.md), without ``turns`` (the predictor adds it: it needs κ)."""
    if not isinstance(fold, FoldGeometry):
        raise ValueError(f"fold must be a FoldGeometry, got {type(fold).__name__}")
    return {
        "type": fold.fold_type,
        "kappa_g": [float(k) for k in fold.kappa_g],
        "widths_mm": [float(w) for w in fold.widths_mm],
        "thickness_mm": float(fold.thickness_mm),
        "concentrated_kappa_g": float(fold.concentrated_kappa_g),
        "compatible": bool(fold.compatible),
        "seam_mismatch": float(fold.seam_mismatch),
        "seam_length_mm": float(fold.seam_length_mm),
    }
