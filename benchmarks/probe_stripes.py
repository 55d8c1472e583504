"""Probe: would a global stripe pattern (Knoeppel et al. 2015) beat streamlines at constant width?

Run:  python benchmarks/probe_stripes.py [--quick]
An experiment, not a slicer method: it prints coverage / overlap / error / time of the level sets of a
stripe phase on the issue-6 patterns, measured by the project's rasteriser, next to the streamline slicer
on the same patterns, so that the trade-off can be compared (benchmarks/results/slicer.md).

Method. The lines are the level set cos(phi) = 0 of a phase phi whose gradient should be omega m, m the
normal to the director and omega = pi / spacing (two level lines per period, spacing apart). phi is
stored as psi = exp(i phi) on the slicer's field grid (cells of spacing / 4); a headless director makes m
defined up to sign, so across a grid edge where the chosen m flips, phi flips too and the edge compares
psi_i with conj(psi_j) (a real-linear, not complex-linear, relation; cos(phi) is unchanged by
conjugation, so the level set is well defined). Energy: sum over grid edges (4 axis + 4 diagonal
directions) of w_e |S psi_j - exp(i omega_e) psi_i|^2, omega_e = omega <m, e>; the weights w_e realise
the tensor a n n^T + m m^T (a = ``anisotropy``: crossing the director costs a times more than
compressing the stripes; a <= 3 on this stencil). The lowest eigenvector (shift-invert Lanczos) gives a
first pattern; its amplitude is free, so it fades where the field is incompatible instead of placing
phase vortices there. ``iterations`` Ginzburg-Landau steps x <- (A + mu)^-1 mu x/|x| pull |psi| to 1 so
that vortices (line ends, printed as U-turns) appear where splay forces them. Level sets are clipped to
the shape and measured as they are: not linked, ordered or filtered for short paths.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_slicer import fold  # noqa: E402
from icfprint import director as D  # noqa: E402
from icfprint.slicer import SliceSettings, slice_field, slice_quality  # noqa: E402
from icfprint.slicer.grid import sample_field  # noqa: E402
from icfprint.slicer.quality import PIXELS_PER_LINE, paint, raster_metrics  # noqa: E402

DIRECTIONS = ((1, 0), (0, 1), (1, 1), (1, -1))  # 0, 90, 45, 135 deg: any tensor up to anisotropy 3


def _pairs(active, di, dj):
    """Index slices of the node pairs (p, p + (di, dj)) that are both active."""
    nx, ny = active.shape
    sp_ = (slice(0, nx - di), slice(0, ny - dj) if dj >= 0 else slice(-dj, ny))
    sq_ = (slice(di, nx), slice(dj, ny) if dj >= 0 else slice(0, ny + dj))
    return sp_, sq_, active[sp_] & active[sq_]


def connection_laplacian(theta, active, cell, spacing, anisotropy):
    """The stripe energy's real 2N x 2N matrix (N active nodes, unknowns (Re psi, Im psi) per node)."""
    idx = -np.ones(active.shape, dtype=np.int64)
    idx[active] = np.arange(int(active.sum()))
    n = int(active.sum())
    mx, my = -np.sin(theta), np.cos(theta)
    omega = np.pi / spacing
    rows, cols, vals = [], [], []
    diag = np.zeros(n)
    a, b = 0.5 * (anisotropy + 1.0), 0.5 * (anisotropy - 1.0)
    for di, dj in DIRECTIONS:
        sp_, sq_, ok = _pairs(active, di, dj)
        p, q = idx[sp_][ok], idx[sq_][ok]
        mpx, mpy, mqx, mqy = mx[sp_][ok], my[sp_][ok], mx[sq_][ok], my[sq_][ok]
        s = np.where(mpx * mqx + mpy * mqy < 0.0, -1.0, 1.0)
        w_phase = omega * 0.5 * ((mpx + s * mqx) * di * cell + (mpy + s * mqy) * dj * cell)
        # director angle of the edge (doubled average), for the anisotropic weight
        two_n = np.arctan2(np.sin(2 * theta[sp_][ok]) + np.sin(2 * theta[sq_][ok]),
                           np.cos(2 * theta[sp_][ok]) + np.cos(2 * theta[sq_][ok]))
        weight = (0.5 * a + b * np.cos(2 * np.arctan2(dj, di) - two_n)) / (di * di + dj * dj)
        c, sn = np.cos(w_phase), np.sin(w_phase)
        block = np.stack([c, -sn, s * sn, s * c], axis=-1).reshape(-1, 2, 2)  # S R(omega_e)
        for r in range(2):
            for k in range(2):
                v = -weight * block[:, r, k]
                rows += [2 * q + r, 2 * p + k]
                cols += [2 * p + k, 2 * q + r]
                vals += [v, v]
        np.add.at(diag, p, weight)
        np.add.at(diag, q, weight)
    rows.append(np.arange(2 * n))
    cols.append(np.arange(2 * n))
    vals.append(np.repeat(diag, 2))
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(2 * n, 2 * n))


def stripe_lines(field, *, spacing, anisotropy, mu, iterations):
    import contourpy
    import shapely

    grid = sample_field(field, cell_mm=spacing / 4, margin_mm=2 * spacing)
    theta = 0.5 * np.arctan2(grid.s2, grid.c2)
    active = grid.signed_distance > -2 * grid.cell_mm  # a little outside: level sets cross the boundary
    A = connection_laplacian(theta, active, grid.cell_mm, spacing, anisotropy)
    # a fixed start vector: ARPACK's default is random, which made the table differ from run to run
    start = np.tile([1.0, 0.0], A.shape[0] // 2)
    _, vec = spla.eigsh(A, k=1, sigma=-1e-4, which="LM", v0=start)
    x = vec[:, 0].reshape(-1, 2)
    if iterations:
        lu = spla.splu((A + mu * sp.identity(A.shape[0])).tocsc())
        for _ in range(iterations):
            x = lu.solve(mu * (x / np.maximum(np.hypot(x[:, 0], x[:, 1]), 1e-300)[:, None]).ravel()).reshape(-1, 2)
    cos_phi = np.full(active.shape, np.nan)
    cos_phi[active] = x[:, 0] / np.maximum(np.hypot(x[:, 0], x[:, 1]), 1e-300)
    nx, ny = active.shape
    xs = grid.origin[0] + grid.cell_mm * np.arange(nx)
    ys = grid.origin[1] + grid.cell_mm * np.arange(ny)
    raw = contourpy.contour_generator(xs, ys, np.ma.masked_invalid(cos_phi.T), line_type="Separate").lines(0.0)
    lines = []
    for line in raw:
        clipped = shapely.intersection(shapely.LineString(line), field.shape)
        for part in getattr(clipped, "geoms", [clipped]):
            if part.geom_type == "LineString" and part.length > 0:
                lines.append(np.asarray(part.coords))
    return lines


def metrics(field, lines, width):
    pts = np.vstack(lines)
    starts = np.concatenate([[0], np.cumsum([len(l) for l in lines])])
    raster = paint(pts, np.full(len(pts), width), starts, field.shape, field.angle, pixel_mm=width / PIXELS_PER_LINE)
    m = raster_metrics(raster)
    lengths = [float(np.linalg.norm(np.diff(l, axis=0), axis=1).sum()) for l in lines]
    return m, len(lines), min(lengths)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="arc strip only")
    args = ap.parse_args(argv)
    cases = {"arc strip 10x2": lambda: D.arc_strip(length_mm=10.0, width_mm=2.0),
             "radial disk r5": lambda: D.radial(shape=D.disk(radius_mm=5.0)),
             "fold S+ 6.5x16": lambda: fold("S+")}
    if args.quick:
        cases = dict(list(cases.items())[:1])
    print("| pattern | method | coverage % | overlap % | error deg | lines | shortest mm | time s |\n"
          "|---|---|---|---|---|---|---|---|")
    for name, make in cases.items():
        field = make()
        t0 = time.perf_counter()
        toolpaths = slice_field(field, SliceSettings())
        elapsed = time.perf_counter() - t0  # slicing only, like the stripe rows (no quality raster)
        q = slice_quality(toolpaths, field)
        print(f"| {name} | streamlines (default) | {100 * q['coverage']:.1f} | {100 * q['overlap']:.1f} | "
              f"{q['angle_error_deg']:.2f} | {q['paths']} | {q['min_path_mm']:.2f} | {elapsed:.2f} |", flush=True)
        for anisotropy, iterations in ((1.0, 0), (1.0, 60), (2.0, 60), (3.0, 60)):
            t0 = time.perf_counter()
            lines = stripe_lines(field, spacing=0.2, anisotropy=anisotropy, mu=0.05, iterations=iterations)
            elapsed = time.perf_counter() - t0
            m, n, shortest = metrics(field, lines, 0.2)
            print(f"| {name} | stripes a={anisotropy:g}, {iterations} GL steps | {100 * m['coverage']:.1f} | "
                  f"{100 * m['overlap']:.1f} | {m['angle_error_deg']:.2f} | {n} | {shortest:.2f} | {elapsed:.2f} |",
                  flush=True)


if __name__ == "__main__":
    main()
