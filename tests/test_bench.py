"""The ridge accuracy-vs-time benchmark (icfprint bench) and its figures."""
from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
from matplotlib.figure import Figure

from icfprint.plot.bench import bench_figure, ridge_figure_axes
from icfprint.predict.ridge import relax_ridge_analytic, relax_ridge_thin

pytest.importorskip("icfprint.predict.ridge_fe", reason="full FE model not available yet")


@pytest.fixture(scope="module")
def quick_bench():
    from icfprint.bench import run_bench

    seen = []
    start = time.perf_counter()
    text, results = run_bench(quick=True, progress=seen.append)
    return text, results, seen, time.perf_counter() - start


def test_quick_bench_runs_fast_and_is_json(quick_bench):
    text, results, seen, wall = quick_bench
    # the contract: --quick under 10 s (measured ~1 s; the margin is for a loaded shared machine)
    assert wall < 10.0
    json.dumps(results)  # serialisable for the report/CLI
    assert seen and all(isinstance(s, str) for s in seen)
    assert "shared" in text and "fig_s5" in text and "fig_s7" in text


def test_quick_bench_covers_every_model_on_both_geometries(quick_bench):
    _, results, _, _ = quick_bench
    assert set(results["geometries"]) == {"fig_s5", "fig_s7"}
    for geo in results["geometries"].values():
        models = {r["model"] for r in geo["runs"]}
        assert models == {"analytic", "thin", "fe"}
        assert geo["reference"]["success"]
        for r in geo["runs"]:
            assert r["wall_s"] > 0 and r["time_ratio_vs_thin_1e-4"] > 0
            assert r["error_vs_reference"] >= 0
        # the ratios' baseline is the thin 1e-4 row itself (a second timing of it put it at 0.7-0.98)
        baseline_row = [r for r in geo["runs"] if r["model"] == "thin" and r["tolerance"] == 1e-4]
        assert len(baseline_row) == 1 and baseline_row[0]["time_ratio_vs_thin_1e-4"] == 1.0


def test_quick_bench_does_not_call_the_fe_target_missed(quick_bench):
    """--quick's reference is FE at 1e-4, so no FE run is measured against a tighter one: the targets
    table said "not reached" for a run that took 0.01 s (user audit)."""
    text, results, _, _ = quick_bench
    rows = [line for line in text.splitlines() if line.startswith("| fig_s")]
    assert len(rows) == 2 and all("not measured" in row and "not reached" not in row for row in rows)


def test_quick_bench_errors_are_the_known_model_errors(quick_bench):
    _, results, _, _ = quick_bench
    # the bench compares against an FE reference computed in the same run: the thin model's
    # error there is its model error (PHYSICS.md: < 1 % at S5, < 2 % at S7), FE's is numerical
    for name, limit in (("fig_s5", 0.01), ("fig_s7", 0.02)):
        runs = results["geometries"][name]["runs"]
        thin = [r for r in runs if r["model"] == "thin"]
        fe = [r for r in runs if r["model"] == "fe"]
        assert all(r["error_vs_reference"] < limit for r in thin)
        # FE at 1e-2 / 1e-3 against a 1e-4 reference: errors at the requested level (x 3 margin)
        assert all(r["error_vs_reference"] < 3 * r["tolerance"] + 1e-4 for r in fe)
        # FE's estimate is honest against the reference
        assert all(r["error_vs_reference"] <= 2 * r["error_estimate"] + 2e-4 for r in fe)


def test_bench_figure_has_log_axes_per_geometry(quick_bench):
    _, results, _, _ = quick_bench
    fig = bench_figure(results)
    assert isinstance(fig, Figure)
    axes = fig.get_axes()
    assert len(axes) == 2
    for ax in axes:
        assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
        assert len(ax.get_lines()) >= 3  # analytic, thin (+ numerical), fe


def test_ridge_figure_axes_draws_wedge_and_profile():
    fig = Figure()
    ax = fig.add_subplot()
    alpha = (0.3 * math.pi, 0.4 * math.pi)
    res = relax_ridge_thin(radius_mm=1.0, thickness_mm=0.01, alpha=alpha)
    ridge_figure_axes(ax, res, 1.0, alpha)
    ridge_figure_axes(ax, relax_ridge_analytic(radius_mm=1.0, thickness_mm=0.01, alpha=alpha), 1.0, alpha,
                      color="tab:green", reference=False)
    lines = ax.get_lines()
    assert len(lines) == 4  # wedge, ridge marker, two profiles
    assert "mm" in ax.get_xlabel() and "mm" in ax.get_ylabel()
    assert ax.get_aspect() == 1.0
    wedge_r, wedge_z = lines[0].get_data()
    # the wedge is S24: at the ridge R = R0, Z = 0, flank 1 rising at slope -tan(a1) in (R, Z)
    i0 = np.argmin(np.abs(wedge_z))
    assert wedge_r[i0] == pytest.approx(1.0, abs=1e-2)
    relaxed_r, _ = lines[2].get_data()
    # blunting pulls the ridge inside the wedge
    assert relaxed_r.max() < 1.0


def test_ridge_figure_axes_reports_a_failed_solve():
    fig = Figure()
    ax = fig.add_subplot()
    alpha = (0.3 * math.pi, 0.4 * math.pi)
    res = relax_ridge_thin(radius_mm=1.0, thickness_mm=0.01, alpha=alpha, tolerance=1e-9, max_nodes=100)
    ridge_figure_axes(ax, res, 1.0, alpha)
    assert any("failed" in t.get_text() for t in ax.texts)
