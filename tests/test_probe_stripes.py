"""The stripe-pattern probe (benchmarks/probe_stripes.py) against fields whose answer is known: on a
uniform director its level sets are straight lines along the director, ``spacing`` apart, also for a
director along y jittered by +-1e-4 rad, whose sampled angle (in (-pi/2, pi/2]) jumps between about
+pi/2 and -pi/2 from sample to sample, so that nearly every grid edge crosses a sign flip of m (the
conjugated edge relation of a headless field)."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from probe_stripes import stripe_lines  # noqa: E402

from icfprint import director as D  # noqa: E402

def _uniform(angle, jitter_seed=None):
    base = D.uniform(shape=D.rect(size_mm=(3.0, 2.0)), angle_rad=angle)
    if jitter_seed is None:
        return base
    rng = np.random.default_rng(jitter_seed)

    class Jittered:
        shape, bounds = base.shape, base.bounds

        @staticmethod
        def angle(x, y):
            x = np.asarray(x, dtype=float)
            return angle + 1e-4 * rng.choice([-1.0, 1.0], size=x.shape)
    return Jittered()


@pytest.mark.parametrize("angle, jitter_seed", [(0.5, None), (0.5 * np.pi, 7)])
def test_uniform_director_gives_straight_lines_one_spacing_apart(angle, jitter_seed):
    field = _uniform(angle, jitter_seed)
    lines = stripe_lines(field, spacing=0.2, anisotropy=1.0, mu=0.05, iterations=10)
    long = [l for l in lines if np.linalg.norm(l[-1] - l[0]) > 1.0]
    assert len(long) >= 8
    n = np.array([np.cos(angle), np.sin(angle)])
    for l in long:  # every line runs along the director (level-set interpolation error << 1 deg)
        chord = (l[-1] - l[0]) / np.linalg.norm(l[-1] - l[0])
        assert np.degrees(np.arccos(min(1.0, abs(chord @ n)))) < 0.5
    # spacing: distance from the middle of each line to the nearest vertex of another line
    pts = np.vstack(long)
    owner = np.concatenate([np.full(len(l), k) for k, l in enumerate(long)])
    tree = cKDTree(pts)
    gaps = []
    for k, l in enumerate(long):
        d, j = tree.query(l[len(l) // 2], k=60)
        gaps.append(d[owner[j] != k].min())
    # 1 %: the nearest contour vertex of the neighbour is within half a vertex gap of the perpendicular
    # foot; contour vertices sit on grid edges, at most cell / cos(angle) apart along a line (1.14 cells
    # at 0.5 rad), so the distance is spacing (1 + at most 1 %); the median is checked
    assert np.median(gaps) == pytest.approx(0.2, rel=0.01)
