"""The seam fit of variable widths (``spacing.seam_fitted_widths``) against an exact tiling.

Independent reference: straight parallel lines placed so that chosen widths tile a rectangle exactly
(each line half its width from its neighbour's band, the outer bands reaching the walls). The midpoint
rule (width = half the distance to each neighbour, summed) misses that tiling wherever the spacing does
not vary linearly; the fit, with a negligible prior, must recover the chosen widths.
"""
import numpy as np
import pytest

from icfprint import director as D
from icfprint.slicer.fill import densify
from icfprint.slicer.grid import sample_field
from icfprint.slicer.spacing import half_extents, seam_fitted_widths

HEIGHT = 3.0


def _tiling(widths):
    """x of lines whose bands of ``widths`` tile [0, total] exactly, and total."""
    x = np.empty(len(widths))
    x[0] = widths[0] / 2
    for k in range(1, len(widths)):
        x[k] = x[k - 1] + (widths[k - 1] + widths[k]) / 2
    return x, x[-1] + widths[-1] / 2


def _setup(chosen):
    x, total = _tiling(chosen)
    field = D.uniform(shape=D.rect(size_mm=(total, HEIGHT)), angle_rad=np.pi / 2)
    grid = sample_field(field, cell_mm=0.01, margin_mm=0.4)
    lines = [densify(np.array([[xk, 0.3], [xk, HEIGHT - 0.3]]), 0.05) for xk in x]
    ext = half_extents(lines, grid, spacing=0.2, cap=0.3)
    midpoint = [el + er for el, er in ext]
    return lines, grid, ext, midpoint


# widths alternating in a way the midpoint rule cannot see (the spacing's second difference is large)
CHOSEN = np.array([0.2, 0.16, 0.24, 0.18, 0.26, 0.2, 0.14, 0.22, 0.2])


def _seam_mismatch(x, widths):
    """Mean |gap| between neighbouring bands, and at the walls (mm)."""
    gaps = np.diff(x) - (widths[:-1] + widths[1:]) / 2
    return np.abs(gaps).mean()


def test_fit_recovers_an_exact_tiling():
    lines, grid, ext, midpoint = _setup(CHOSEN)
    x = np.array([l[0, 0] for l in lines])
    mid = np.array([np.median(w) for w in midpoint])
    fitted = seam_fitted_widths(lines, midpoint, ext, grid, spacing=0.2, cap=0.3, outside_tolerance=0.0,
                                width_limits=(0.05, 0.5), prior_weight=1e-4)
    got = np.array([np.median(w) for w in fitted])
    # The midpoint rule is off by up to 0.03 mm here; the fit recovers the tiling to the probe's
    # bisection resolution (cap / 8 / 2^5 ~ 1 um on each half-extent) plus the small prior's pull.
    assert np.abs(mid - CHOSEN).max() > 0.02
    assert np.abs(got - CHOSEN).max() < 3e-3
    assert _seam_mismatch(x, got) < 0.1 * _seam_mismatch(x, mid)
    # every vertex of a line gets the same width (the field and the lines are uniform along y)
    assert max(np.ptp(w) for w in fitted) < 1e-3


def test_default_prior_still_shrinks_the_mismatch_and_respects_the_range():
    lines, grid, ext, midpoint = _setup(CHOSEN)
    x = np.array([l[0, 0] for l in lines])
    mid = np.array([np.median(w) for w in midpoint])
    fitted = seam_fitted_widths(lines, midpoint, ext, grid, spacing=0.2, cap=0.3, outside_tolerance=0.0,
                                width_limits=(0.12, 0.28))
    got = np.array([np.median(w) for w in fitted])
    assert _seam_mismatch(x, got) < 0.5 * _seam_mismatch(x, mid)
    assert min(w.min() for w in fitted) >= 0.12 and max(w.max() for w in fitted) <= 0.28


def test_linear_spacing_keeps_the_midpoint_widths():
    """Where the spacing varies linearly the midpoint rule already tiles; the fit must not move it."""
    chosen = np.linspace(0.15, 0.25, 9)
    x, _ = _tiling(chosen)
    lines, grid, ext, midpoint = _setup(chosen)
    fitted = seam_fitted_widths(lines, midpoint, ext, grid, spacing=0.2, cap=0.3, outside_tolerance=0.0,
                                width_limits=(0.05, 0.5))
    interior = slice(1, -1)  # the outer lines' midpoint widths are set by the walls
    got = np.array([np.median(w) for w in fitted])[interior]
    mid = np.array([np.median(w) for w in midpoint])[interior]
    assert got == pytest.approx(mid, abs=2e-3)


def test_no_lines():
    grid = sample_field(D.uniform(shape=D.rect(size_mm=(1, 1)), angle_rad=0.0), cell_mm=0.05, margin_mm=0.2)
    assert seam_fitted_widths([], [], [], grid, spacing=0.2, cap=0.3, outside_tolerance=0.0,
                              width_limits=(0.1, 0.3)) == []
