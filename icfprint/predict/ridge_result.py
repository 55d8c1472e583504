"""The result record every ridge model returns (analytic S37/S38, thin S40/S41, full FE S25–S28).

Kept in its own module so the models can live in separate files without importing each other.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import math

import numpy as np


@dataclass(frozen=True, kw_only=True, eq=False)
class RidgeResult:
    model: str  # "analytic" | "thin" | "fe"
    success: bool
    message: str
    niter: int  # Newton/BVP iterations (0 for closed forms)
    f_mm: float  # blunting length f = sqrt(2 R0 t / 3) (S35 text)
    energy_per_length: float  # rho_r = E_r / (2 pi R0), per unit shear modulus (mm^2)
    error_estimate: float  # estimated relative numerical error of energy_per_length (0 for closed forms)
    valid: bool  # the model's own assumptions hold for this geometry
    validity_note: str  # why (or why not) valid
    wall_s: float
    s_mm: np.ndarray  # arclength along the reference slice, seam at s = 0, flank 1 at s > 0 (S24)
    dR_mm: np.ndarray  # R(s) - Rbar(s)
    Z_mm: np.ndarray  # Z(s) of the relaxed slice
    extra: dict = field(default_factory=dict)  # model-specific diagnostics (mesh size, tolerance used, ...)

    def to_report(self, max_points: int = 201) -> dict:
        """The report's prediction.ridge section (DESIGN.md); the profile is thinned to max_points."""
        step = max(1, int(np.ceil(len(self.s_mm) / max_points)))
        keep = np.arange(0, len(self.s_mm), step)
        return {
            "model": self.model,
            "success": bool(self.success),
            "message": self.message,
            "niter": int(self.niter),
            "f_mm": float(self.f_mm),
            "energy_per_length": float(self.energy_per_length),
            "profile": {
                "s_mm": [float(v) for v in self.s_mm[keep]],
                "dR_mm": [float(v) for v in self.dR_mm[keep]],
                "Z_mm": [float(v) for v in self.Z_mm[keep]],
            },
            "error_estimate": float(self.error_estimate),
            "valid": bool(self.valid),
            "validity_note": self.validity_note,
            "wall_s": float(self.wall_s),
        }


def check_ridge_geometry(radius_mm, thickness_mm, alpha) -> tuple[float, float, float, float]:
    """Validate scalar inputs shared by all models; returns (R0, t, a1, a2) as floats."""
    try:
        r0 = float(radius_mm)
        t = float(thickness_mm)
    except (TypeError, ValueError):
        raise ValueError("radius_mm and thickness_mm must be numbers (mm)") from None
    if not (math.isfinite(r0) and r0 > 0):
        raise ValueError(f"radius_mm must be a finite number > 0, got {radius_mm!r}")
    if not (math.isfinite(t) and t > 0):
        raise ValueError(f"thickness_mm must be a finite number > 0, got {thickness_mm!r}")
    if t >= r0:
        raise ValueError(f"thickness_mm must be smaller than radius_mm, got t={t} >= R0={r0}")
    try:
        a1, a2 = (float(a) for a in alpha)
    except (TypeError, ValueError):
        raise ValueError(f"alpha must be a pair (a1, a2) of angles in radians, got {alpha!r}") from None
    for name, a in (("alpha[0]", a1), ("alpha[1]", a2)):
        if not (math.isfinite(a) and 0.0 < a < math.pi):
            raise ValueError(f"{name} must lie in the open interval (0, pi) radians, got {a!r}")
    return r0, t, a1, a2


def check_flank_lengths(flank_lengths_mm) -> tuple[float, float] | None:
    """None, or the two flank lengths (mm) as floats, each finite and > 0 (shared by all models)."""
    if flank_lengths_mm is None:
        return None
    try:
        l1, l2 = (float(v) for v in flank_lengths_mm)
    except (TypeError, ValueError):
        raise ValueError(
            f"flank_lengths_mm must be None or a pair (l1, l2) in mm, got {flank_lengths_mm!r}"
        ) from None
    for name, v in (("flank_lengths_mm[0]", l1), ("flank_lengths_mm[1]", l2)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a finite length > 0 mm, got {v!r}")
    return l1, l2
