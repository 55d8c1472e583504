"""Preview of toolpaths: paths coloured by director error (or by printed angle), travel dashed, shape outline.

Builds a ``matplotlib.figure.Figure`` directly (no pyplot state) and returns it; the caller saves it.
"""
from __future__ import annotations

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from ..scene import PATHS_COLOURS
from . import plan_view


def paths_figure(toolpaths, field, *, layer: int = 0, colour_by: str = "error", size_in: float = 7.0) -> Figure:
    """Figure of one layer of ``toolpaths`` over ``field``'s shape, in mm with equal aspect.

    ``colour_by="error"`` colours each segment by its angle to the target director (deg, 0..90);
    ``"angle"`` by the printed direction (deg, -90..90, cyclic colour map). Travel moves between
    consecutive paths of the layer are dashed grey.
    """
    if colour_by not in PATHS_COLOURS:
        raise ValueError(f"colour_by must be one of {PATHS_COLOURS}, got {colour_by!r}")
    layers = np.asarray(toolpaths.layer)
    if toolpaths.n_paths and not (0 <= layer < toolpaths.n_layers):
        raise ValueError(f"layer must be in [0, {toolpaths.n_layers - 1}], got {layer!r}")
    xmin, ymin, xmax, ymax = field.bounds
    aspect = (ymax - ymin) / max(xmax - xmin, 1e-9)
    fig = Figure(figsize=(size_in, max(2.5, min(size_in, size_in * aspect + 1.2))), dpi=150)
    ax = fig.add_subplot(1, 1, 1)
    shape = field.shape
    for poly in getattr(shape, "geoms", [shape]):
        for ring in [poly.exterior, *poly.interiors]:
            xy = np.asarray(ring.coords)
            ax.plot(xy[:, 0], xy[:, 1], color="black", lw=0.8)
    selected = np.flatnonzero(layers == layer)
    segments, values, travel = [], [], []
    seg_offsets = np.concatenate([[0], np.cumsum(np.diff(toolpaths.starts) - 1)])
    previous_end = None
    for p in selected:
        path = toolpaths.path(p)
        segs = np.stack([path[:-1], path[1:]], axis=1)
        segments.append(segs)
        if colour_by == "error":
            values.append(np.degrees(toolpaths.director_error_rad[seg_offsets[p]:seg_offsets[p + 1]]))
        else:
            d = np.diff(path, axis=0)
            ang = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
            values.append(np.mod(ang + 90.0, 180.0) - 90.0)
        if previous_end is not None:
            travel.append(np.stack([previous_end, path[0]]))
        previous_end = path[-1]
    width_pt = _line_width_points(fig, ax, float(np.median(toolpaths.width_mm)) if toolpaths.n_paths else 0.2,
                                  (xmin, xmax), size_in)
    if segments:
        segs = np.concatenate(segments)
        vals = np.concatenate(values)
        if colour_by == "error":
            coll = LineCollection(segs, cmap="viridis", linewidths=width_pt, capstyle="butt")
            coll.set_clim(0.0, max(10.0, float(np.percentile(vals, 99.5)) if vals.size else 10.0))
            label = "angle to director (deg)"
        else:
            coll = LineCollection(segs, cmap="twilight", linewidths=width_pt, capstyle="butt")
            coll.set_clim(-90.0, 90.0)
            label = "printed direction (deg)"
        coll.set_array(vals)
        ax.add_collection(coll)
        fig.colorbar(coll, ax=ax, label=label, shrink=0.8)
    if travel:
        ax.add_collection(LineCollection(np.asarray(travel), colors="0.45", linewidths=0.6, linestyles="--"))
    plan_view(ax, (xmin, ymin, xmax, ymax), f"{getattr(field, 'name', 'pattern')}: layer {layer}, "
                                            f"{len(selected)} paths")
    return fig


def _line_width_points(fig, ax, width_mm: float, xlim, size_in: float) -> float:
    """Approximate plotted line width (points) that matches the printed width in mm at this scale."""
    span = max(xlim[1] - xlim[0], 1e-9) * 1.1
    axes_width_in = 0.7 * size_in
    return max(0.3, width_mm / span * axes_width_in * 72.0 * 0.9)
