"""Toolpaths: the slicer's output and the G-code planner's input, as ragged arrays.

Coordinates are in the scene's reference frame (mm), before the printer's origin offset; the planner
translates them onto the bed. Path ``p`` owns the vertices ``points[starts[p]:starts[p + 1]]``; a path
is printed from its first vertex to its last, and everything between two paths is a travel move.
Ragged arrays (rather than a list of arrays) keep the hot paths vectorised: the planner, the writer
and the quality rasteriser work on whole arrays.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def printed_segment_width(width_from, width_to):
    """The width a segment prints (mm): a G-code move meters one E, so one cross-section, and the marlin
    cross-section is linear in the width (``gcode.plan.line_cross_section``), so the segment prints the
    mean of its two vertices' widths along its whole length. The planner's E and the quality raster
    both take it from here, so the report scores the band the printer lays, not a taper it cannot."""
    return 0.5 * (np.asarray(width_from, dtype=float) + np.asarray(width_to, dtype=float))


def layer_z(layer: np.ndarray, layer_height_mm: float) -> np.ndarray:
    """Nozzle height of a layer: the top of the layer, (k + 1) x layer height (the G-code planner adds any
    first-layer offset: ``gcode.plan.nozzle_heights``)."""
    return (np.asarray(layer) + 1) * layer_height_mm


@dataclass(frozen=True, kw_only=True, eq=False)
class Toolpaths:
    points: np.ndarray  # (N, 2) float, vertex positions in mm (reference frame)
    starts: np.ndarray  # (P + 1,) int, path p is points[starts[p]:starts[p + 1]]; starts[0] = 0, starts[-1] = N
    layer: np.ndarray  # (P,) int, 0-based layer index of each path (paths are sorted by layer)
    z_mm: np.ndarray  # (P,) float, nozzle height of each path above the bed (top of its layer)
    width_mm: np.ndarray  # (N,) float, line width at each vertex (constant unless variable width)
    director_error_rad: np.ndarray  # (N - P,) float, angle between each segment and the target director, in [0, pi/2]
    layer_height_mm: float
    # per printed layer, the mean turn (deg) the slicer's constant-width bend was allowed (None where the
    # layer was not bent; a trailing layer without paths may have one too); empty when the paths were not
    # sliced from a field (calibration prints)
    bend_budget_deg: tuple = ()
    # per printed layer, how the slicer laid its lines out ("streamlines" or "radial fan",
    # ``slicer.layers.METHODS``); empty when the paths were not sliced from a field
    layer_methods: tuple = ()

    def __post_init__(self) -> None:
        n, p = len(self.points), len(self.layer)
        if self.points.ndim != 2 or self.points.shape[1] != 2:
            raise ValueError("Toolpaths.points must have shape (N, 2)")
        if self.starts.shape != (p + 1,) or self.starts[0] != 0 or self.starts[-1] != n:
            raise ValueError("Toolpaths.starts must have P + 1 offsets from 0 to N")
        if np.any(np.diff(self.starts) < 2):
            raise ValueError("every toolpath needs at least two vertices")
        if self.z_mm.shape != (p,) or self.width_mm.shape != (n,):
            raise ValueError("Toolpaths.z_mm must have shape (P,) and width_mm shape (N,)")
        if self.bend_budget_deg and len(self.bend_budget_deg) < self.n_layers:
            raise ValueError("Toolpaths.bend_budget_deg must have an entry for every layer (or none)")
        if self.layer_methods and len(self.layer_methods) < self.n_layers:
            raise ValueError("Toolpaths.layer_methods must have an entry for every layer (or none)")
        if self.director_error_rad.shape != (n - p,):
            raise ValueError("Toolpaths.director_error_rad must have one value per segment (N - P)")

    @property
    def n_paths(self) -> int:
        return len(self.layer)

    @property
    def n_layers(self) -> int:
        return int(self.layer.max()) + 1 if self.n_paths else 0

    def path(self, p: int) -> np.ndarray:
        """Vertices of path p, shape (n_p, 2)."""
        return self.points[self.starts[p]:self.starts[p + 1]]

    def segment_mask(self) -> np.ndarray:
        """Boolean mask over consecutive vertex pairs (N - 1,) that are segments inside one path."""
        inside = np.ones(max(len(self.points) - 1, 0), dtype=bool)
        inside[self.starts[1:-1] - 1] = False
        return inside

    def segment_lengths(self) -> np.ndarray:
        """Length of every printed segment, (N - P,), in path order."""
        d = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        return d[self.segment_mask()]

    def path_lengths(self) -> np.ndarray:
        """Printed length of each path, (P,)."""
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        return cum[self.starts[1:] - 1] - cum[self.starts[:-1]]
