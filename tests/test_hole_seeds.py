"""Hole seeding (fill._hole_seeds) against a plain reference: one seed per block of cells, the block's
peak of largest room (ties to the first cell in row-major order), seeds ordered by room (ties likewise).
The reference sorts every peak and keeps the first of each block, the way the slicer did before its
tiled-argmax speed-up; random rasters with plateaus (many equal rooms) and blocks cut by the raster edge."""
from __future__ import annotations

import types

import numpy as np
import pytest
from scipy import ndimage

from icfprint.slicer.fill import _hole_seeds
from icfprint.slicer.grid import FieldGrid


def _reference(grid, blocked, d_test, min_gap, half_width):
    free = ~blocked
    gap = ndimage.distance_transform_edt(free) * grid.cell_mm + d_test
    room = np.minimum(gap, grid.signed_distance + half_width)
    candidate = (gap >= min_gap) & (grid.signed_distance > half_width) & grid.inside
    peak = candidate & (room >= ndimage.maximum_filter(np.where(candidate, room, 0.0), size=5) - 1e-12)
    i, j = np.nonzero(peak)
    order = np.argsort(-room[i, j], kind="stable")
    i, j = i[order], j[order]
    block = max(int(min_gap / grid.cell_mm), 1)
    _, first = np.unique((i // block) * (grid.shape[1] // block + 1) + j // block, return_index=True)
    first = np.sort(first)
    i, j = i[first], j[first]
    return np.stack([grid.origin[0] + i * grid.cell_mm, grid.origin[1] + j * grid.cell_mm], axis=1)


@pytest.mark.parametrize("seed, shape, min_gap, density", [(0, (37, 23), 0.14, 0.6), (1, (40, 40), 0.25, 0.03),
                                                           (2, (19, 53), 0.05, 0.6), (3, (64, 31), 0.33, 0.01)])
def test_hole_seeds_match_the_sorting_reference(seed, shape, min_gap, density):
    rng = np.random.default_rng(seed)
    nx, ny = shape
    cell = 0.05
    inside = np.ones(shape, dtype=bool)
    inside[:2, :] = inside[-2:, :] = inside[:, :2] = inside[:, -2:] = False
    # signed distance quantised to a few values, so that rooms tie on plateaus
    ii, jj = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    edge = np.minimum(np.minimum(ii, nx - 1 - ii), np.minimum(jj, ny - 1 - jj))
    signed = np.round(edge * cell - 0.075, 2)
    grid = FieldGrid(origin=(0.0, 0.0), cell_mm=cell, c2=np.ones(shape), s2=np.zeros(shape), inside=inside,
                     signed_distance=signed)
    blocked_grid = rng.random(shape) < density
    # the raster has half the grid's cell: every second raster cell is a grid node
    blocked = np.zeros((2 * nx, 2 * ny), dtype=bool)
    blocked[::2, ::2] = blocked_grid
    rasters = types.SimpleNamespace(separation=blocked)
    got = _hole_seeds(grid, rasters, 0.15, min_gap, 0.1)
    want = _reference(grid, blocked_grid, 0.15, min_gap, 0.1)
    assert len(want) > 0
    np.testing.assert_array_equal(got, want)
