"""Spontaneous stretches of the actuated LCE (SI section 7) and the presets measured there.

``lambda_par`` (λ∥) is the stretch along the director, ``lambda_perp`` (λ⊥) perpendicular to it in the
plane, ``lambda_thick`` the thickness stretch. λ∥ = λ⊥ is legal: the metric is then isotropic and
nothing folds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class Material:
    lambda_par: float
    lambda_perp: float
    lambda_thick: float
    preset: str | None = None

    def __post_init__(self) -> None:
        for key in ("lambda_par", "lambda_perp", "lambda_thick"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"material.{key} must be a finite number > 0, got {value!r}")


def incompressible_thickness(lambda_par: float, lambda_perp: float) -> float:
    """Thickness stretch of an incompressible sheet: λ∥ λ⊥ λ_t = 1."""
    return 1.0 / (lambda_par * lambda_perp)


# Thermal: hot-plate measurement, Fig S11; incompressible. Swelling in toluene, Fig S10: volume is not
# conserved, and the thickness swells "slightly less than λ⊥"; λ⊥ is the default, overridable.
PRESETS: dict[str, Material] = {
    "thermal": Material(lambda_par=0.5, lambda_perp=1.33,
                        lambda_thick=incompressible_thickness(0.5, 1.33), preset="thermal"),
    "swelling": Material(lambda_par=0.9, lambda_perp=2.4, lambda_thick=2.4, preset="swelling"),
}

THICKNESS_NOTES: dict[str, str] = {
    "thermal": "lambda_thick = 1/(lambda_par*lambda_perp) (incompressible)",
    "swelling": "lambda_thick defaults to lambda_perp (SI Fig S10: measured slightly less)",
    "custom": "lambda_thick defaults to 1/(lambda_par*lambda_perp) (incompressible)",
}


def thickness_note(material: Material) -> str:
    """Where the material's lambda_thick comes from: the preset's (or the incompressible) rule, or the
    scene, where it differs from that rule's value (review: an overridden lambda_thick was reported with
    the rule's note)."""
    key = material.preset or "custom"
    default = (PRESETS[material.preset].lambda_thick if material.preset else
               incompressible_thickness(material.lambda_par, material.lambda_perp))
    if math.isclose(material.lambda_thick, default, rel_tol=1e-12):
        return THICKNESS_NOTES[key]
    return f"lambda_thick given in the scene (the default would be {default:.6g}: {THICKNESS_NOTES[key]})"
