"""Figures. Every plotting function builds a ``matplotlib.figure.Figure`` directly (no pyplot, no
global state) and returns it; ``figure_png`` renders one to PNG bytes for the output writer."""
from __future__ import annotations

import io


def figure_png(fig, dpi: int = 110) -> bytes:
    """Render a Figure to PNG bytes. Metadata is fixed so the same figure gives the same bytes."""
    buffer = io.BytesIO()
    # tight: constrained layout does not see 3D axes' labels, and the preview clipped its x label (user audit)
    fig.savefig(buffer, format="png", dpi=dpi, metadata={"Software": None}, bbox_inches="tight", pad_inches=0.08)
    return buffer.getvalue()


def plan_view(ax, bounds, title: str) -> None:
    """A flat (x, y) view in mm with equal aspect and a 5 % margin around ``bounds``."""
    xmin, ymin, xmax, ymax = bounds
    pad = 0.05 * max(xmax - xmin, ymax - ymin)
    ax.set_xlim(xmin - pad, xmax + pad)
    ax.set_ylim(ymin - pad, ymax + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title(title)
