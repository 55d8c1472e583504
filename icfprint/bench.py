"""Accuracy versus wall time of the ridge models (the code behind ``icfprint bench``).

On the Fig S5 (R0 = 1, t = 0.01, alpha = 0.3 pi / 0.4 pi) and Fig S7 (R0 = 2, t = 0.01,
alpha = 0.115 pi both) geometries, every model (analytic S37/S38, thin S40 BVP, full FE) runs at
several resolutions and is compared with a converged FE reference computed in the same run
(Richardson-extrapolated FE at a very tight tolerance). Two errors per run:

* ``error_vs_reference``: |rho / rho_ref - 1|, model error plus numerical error;
* ``numerical_error``: against the same model converged (FE: the reference itself; thin: the thin
  model at 1e-9; analytic: 0, a closed form).

Wall times are the best of a few repeats (a shared machine is noisy); the analytic model is timed
vectorised over many geometries and divided. Times are also given as ratios to the thin model at
its default tolerance (1e-4), measured in the same run, so tables from different machines compare.

``run_model_error_grid`` is the slower measurement behind the model-error bounds that ``auto`` uses
(:func:`icfprint.predict.ridge.model_error_estimate`).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from icfprint.predict import ridge

MACHINE_NOTE = ("measured on a shared 2-core machine while other jobs ran: wall times are noisy "
                "(best of repeats); compare the ratios, which are measured in the same run")


@dataclass(frozen=True, kw_only=True)
class BenchGeometry:
    name: str
    radius_mm: float
    thickness_mm: float
    alpha: tuple[float, float]


GEOMETRIES = (
    BenchGeometry(name="fig_s5", radius_mm=1.0, thickness_mm=0.01, alpha=(0.3 * math.pi, 0.4 * math.pi)),
    BenchGeometry(name="fig_s7", radius_mm=2.0, thickness_mm=0.01, alpha=(0.115 * math.pi, 0.115 * math.pi)),
)

# (reference FE tolerance, FE tolerances, thin tolerances, analytic batch size, repeats)
_PLAN = {
    False: dict(reference=1e-6, fe=(1e-2, 1e-3, 1e-4, 1e-5), thin=(1e-2, 1e-4, 1e-6, 1e-8),
                thin_reference=1e-9, batch=10_000, repeats=3),
    True: dict(reference=1e-4, fe=(1e-2, 1e-3), thin=(1e-4, 1e-6), thin_reference=1e-8,
               batch=1_000, repeats=1),
}
TARGETS = {"fe_s_at_1e-4": 0.2, "thin_s_at_1e-6": 0.05, "analytic_s_per_geometry": 1e-5}
THIN_BASELINE_TOLERANCE = 1e-4  # the time ratios' baseline: the thin model at its default tolerance


def _best_time(fn, repeats: int):
    """(result of the last call, the smallest wall time over ``repeats`` calls after one untimed
    warm-up call, so imports and first-call caches are not billed to whichever model runs first)."""
    result = fn()
    best = math.inf
    for _ in range(max(1, repeats)):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return result, best


def _geometry_kwargs(g: BenchGeometry) -> dict:
    return dict(radius_mm=g.radius_mm, thickness_mm=g.thickness_mm, alpha=g.alpha)


def _run_row(model, tolerance, result, wall, reference, numerical_reference):
    rho = result.energy_per_length
    return {
        "model": model, "tolerance": tolerance, "wall_s": wall, "success": bool(result.success),
        "energy_per_length": float(rho),
        "error_vs_reference": float(abs(rho / reference - 1)),
        "numerical_error": float(abs(rho / numerical_reference - 1)) if numerical_reference else 0.0,
        "error_estimate": float(result.error_estimate),
    }


def _bench_geometry(g: BenchGeometry, plan: dict, progress) -> dict:
    from icfprint.predict.ridge_fe import relax_ridge_fe

    kw = _geometry_kwargs(g)
    _say(progress, f"{g.name}: FE reference (tolerance {plan['reference']:g})")
    start = time.perf_counter()
    ref = relax_ridge_fe(**kw, tolerance=plan["reference"])
    ref_wall = time.perf_counter() - start
    reference = float(ref.extra.get("richardson_energy_per_length", ref.energy_per_length))
    rows = []
    thin_ref = ridge.relax_ridge_thin(**kw, tolerance=plan["thin_reference"]).energy_per_length
    for tol in plan["thin"]:
        _say(progress, f"{g.name}: thin, tolerance {tol:g}")
        res, wall = _best_time(lambda: ridge.relax_ridge_thin(**kw, tolerance=tol), plan["repeats"])
        rows.append(_run_row("thin", tol, res, wall, reference, thin_ref))
    for tol in plan["fe"]:
        _say(progress, f"{g.name}: fe, tolerance {tol:g}")
        # FE is the expensive one: fewer repeats
        res, wall = _best_time(lambda: relax_ridge_fe(**kw, tolerance=tol), max(1, plan["repeats"] - 1))
        rows.append(_run_row("fe", tol, res, wall, reference, reference))

    _say(progress, f"{g.name}: analytic, {plan['batch']} geometries vectorised")
    n = plan["batch"]
    # the same geometry repeated n times (plus a tiny spread so nothing is constant-folded)
    radius = np.full(n, g.radius_mm) * (1 + 1e-9 * np.arange(n))
    thickness = np.full(n, g.thickness_mm)
    a1, a2 = np.full(n, g.alpha[0]), np.full(n, g.alpha[1])
    batch, batch_wall = _best_time(lambda: ridge.analytic_ridge_batch(radius, thickness, a1, a2), plan["repeats"])
    single, single_wall = _best_time(lambda: ridge.relax_ridge_analytic(**kw), plan["repeats"])
    rho_a = float(batch["energy_per_length"][0])
    rows.append({"model": "analytic", "tolerance": None, "wall_s": batch_wall / n, "success": True,
                 "energy_per_length": rho_a, "error_vs_reference": abs(rho_a / reference - 1),
                 "numerical_error": 0.0, "error_estimate": 0.0, "batch": n,
                 "single_call_s": single_wall, "valid": bool(single.valid)})
    # baseline for the time ratios: the thin model's own row at its default tolerance (every plan runs
    # it), not a second timing of the same call, whose noise put that row at 0.7-0.98 (user audit)
    baseline = next(r["wall_s"] for r in rows if r["model"] == "thin" and r["tolerance"] == THIN_BASELINE_TOLERANCE)
    for row in rows:
        row["time_ratio_vs_thin_1e-4"] = row["wall_s"] / baseline
    return {
        "radius_mm": g.radius_mm, "thickness_mm": g.thickness_mm, "alpha": list(g.alpha),
        "alpha_over_pi": [a / math.pi for a in g.alpha],
        "reference": {"model": "fe", "tolerance": plan["reference"], "energy_per_length": reference,
                      "error_estimate": float(ref.error_estimate), "wall_s": ref_wall,
                      "success": bool(ref.success), "message": ref.message},
        "baseline_thin_1e-4_s": baseline,
        "runs": rows,
    }


def _say(progress, text: str) -> None:
    if progress is not None:
        progress(text)


def _targets(results: dict) -> dict:
    """Time to reach each target accuracy (the fastest run that meets it), per geometry."""
    out = {}
    for name, geo in results["geometries"].items():
        def fastest(model, limit):
            ok = [r["wall_s"] for r in geo["runs"] if r["model"] == model and r["numerical_error"] <= limit]
            return min(ok) if ok else None
        analytic = [r for r in geo["runs"] if r["model"] == "analytic"][0]
        out[name] = {"fe_s_at_1e-4": fastest("fe", 1e-4), "thin_s_at_1e-6": fastest("thin", 1e-6),
                     "analytic_s_per_geometry": analytic["wall_s"]}
    return out


def format_tables(results: dict) -> str:
    """Markdown tables of a :func:`run_bench` result."""
    lines = [f"# Ridge models: accuracy versus wall time{' (quick)' if results['quick'] else ''}", "",
             f"Note: {results['machine_note']}.", "",
             "Error vs reference: |rho/rho_ref - 1| against a converged full FE relaxation "
             "(Richardson-extrapolated, computed in the same run): model plus numerical error. "
             "Numerical error: against the same model converged. Time ratio: wall time / thin model at "
             "tolerance 1e-4 in the same run. Analytic: vectorised over N geometries, time per geometry.", ""]
    for name, geo in results["geometries"].items():
        ref = geo["reference"]
        lines += [f"## {name}: R0 = {geo['radius_mm']:g} mm, t = {geo['thickness_mm']:g} mm, "
                  f"alpha = ({geo['alpha_over_pi'][0]:g}, {geo['alpha_over_pi'][1]:g}) pi", "",
                  f"Reference: FE at tolerance {ref['tolerance']:g}, rho_ref = {ref['energy_per_length']:.8e} mm^2 "
                  f"(estimate {ref['error_estimate']:.1e}, {ref['wall_s']:.2f} s).", "",
                  "| model | tolerance | wall time (s) | time ratio | rho (mm^2) | error vs reference "
                  "| numerical error | error estimate |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in geo["runs"]:
            tol = "closed form" if r["tolerance"] is None else f"{r['tolerance']:.0e}"
            model = r["model"] + (f" (N = {r['batch']})" if r["model"] == "analytic" else "")
            flag = "" if r["success"] else " (not converged)"
            lines.append(f"| {model}{flag} | {tol} | {r['wall_s']:.3g} | {r['time_ratio_vs_thin_1e-4']:.3g} "
                         f"| {r['energy_per_length']:.6e} | {r['error_vs_reference']:.2e} "
                         f"| {r['numerical_error']:.2e} | {r['error_estimate']:.1e} |")
        lines.append("")
    lines += ["## Targets (fastest run meeting the accuracy)", "",
              "| geometry | FE at 1e-4 (target 0.2 s) | thin at 1e-6 (target 0.05 s) | analytic per geometry |",
              "|---|---|---|---|"]

    def fmt(v):
        return "not reached" if v is None else f"{v:.3g} s"
    # --quick takes FE at 1e-4 as its reference, so no run of it is measured against a tighter one
    fe_unmeasured = "not measured (--quick: FE at 1e-4 is the reference)" if results["quick"] else None
    for name, tgt in results["targets"].items():
        fe = fe_unmeasured if fe_unmeasured and tgt["fe_s_at_1e-4"] is None else fmt(tgt["fe_s_at_1e-4"])
        lines.append(f"| {name} | {fe} | {fmt(tgt['thin_s_at_1e-6'])} "
                     f"| {tgt['analytic_s_per_geometry'] * 1e6:.3g} us |")
    lines.append("")
    return "\n".join(lines)


def run_bench(quick: bool = False, progress=None) -> tuple[str, dict]:
    """Run the accuracy-vs-time benchmark; returns (markdown tables, results dict).

    ``quick``: fewer resolutions and a looser reference (under ~10 s, for tests).
    ``progress``: None or a callable taking one str (what is running now), e.g. for a status line.
    The results dict is JSON-serialisable: {"quick", "machine_note", "targets_s": TARGETS,
    "geometries": {name: {"reference": {...}, "runs": [row, ...], ...}}, "targets": {name: {...}}}
    with one row per run: model, tolerance, wall_s, success, energy_per_length,
    error_vs_reference, numerical_error, error_estimate, time_ratio_vs_thin_1e-4.
    """
    plan = _PLAN[bool(quick)]
    results = {"quick": bool(quick), "machine_note": MACHINE_NOTE, "targets_s": dict(TARGETS),
               "geometries": {g.name: _bench_geometry(g, plan, progress) for g in GEOMETRIES}}
    results["targets"] = _targets(results)
    return format_tables(results), results


# ----------------------------------------------------------------------------------------------
# model error grid (evidence for ridge.model_error_estimate)
# ----------------------------------------------------------------------------------------------
MODEL_ERROR_T_OVER_R = (1e-3, 3e-3, 1e-2, 3e-2)
MODEL_ERROR_ALPHAS = tuple((a, a) for a in (0.03, 0.06, 0.1, 0.15, 0.2, 0.3, 0.4, 0.45, 0.55, 0.6, 0.7, 0.8,
                                           0.9, 0.95)) + ((0.1, 0.4), (0.3, 0.4), (0.2, 0.6), (0.45, 0.5),
                                                          (0.7, 0.8), (0.05, 0.3))


def _random_geometries(count: int, seed: int) -> list:
    """(t/R0, (a1/pi, a2/pi)) drawn log-uniformly in t/R0 over the measured range and uniformly in
    the angles, skipping near-flat folds (no ridge to compare); a seeded Generator, no global RNG."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        a = rng.uniform(0.04, 0.96, 2)
        tr = float(10 ** rng.uniform(-3, math.log10(0.03)))
        if abs(math.cos(a[0] * math.pi) + math.cos(a[1] * math.pi)) > 0.05:
            out.append((tr, (float(a[0]), float(a[1]))))
    return out


def run_model_error_grid(*, t_over_r=MODEL_ERROR_T_OVER_R, alphas_over_pi=MODEL_ERROR_ALPHAS,
                         random_geometries: int = 24, seed: int = 7, fe_tolerance=1e-4,
                         progress=None) -> tuple[str, list]:
    """Measure thin and analytic model errors against full FE on a grid; returns (markdown, rows).

    The grid (every t_over_r x alphas_over_pi) fixes the constants of the bounds; the
    ``random_geometries`` extra cases (seeded) are a validation set the constants were not fitted to.

    Each row: t_over_r, alpha_over_pi, rho_fe, fe_error_estimate, rho_thin, rho_analytic,
    thin_error, analytic_error (relative to FE), k_measured = |rho_thin - rho_fe| / rho_S40 /
    sqrt(t/R0) and the bounds of ridge.model_error_estimate (thin_bound, analytic_bound).
    """
    from icfprint.predict.ridge_fe import relax_ridge_fe

    rows = []
    cases = [(tr, a_pi, "grid") for tr in t_over_r for a_pi in alphas_over_pi]
    cases += [(tr, a_pi, "random") for tr, a_pi in _random_geometries(random_geometries, seed)]
    for tr, a_pi, kind in cases:
        alpha = (a_pi[0] * math.pi, a_pi[1] * math.pi)
        kw = dict(radius_mm=1.0, thickness_mm=tr, alpha=alpha)
        _say(progress, f"model errors: t/R0 = {tr:g}, alpha = {a_pi} pi")
        fe = relax_ridge_fe(**kw, tolerance=fe_tolerance)
        thin = ridge.relax_ridge_thin(**kw, tolerance=1e-7)
        ana = ridge.relax_ridge_analytic(**kw)
        bounds = ridge.model_error_estimate(**kw)
        rows.append({
            "set": kind, "t_over_r": tr, "alpha_over_pi": list(a_pi), "rho_fe": fe.energy_per_length,
            "fe_error_estimate": fe.error_estimate, "fe_success": bool(fe.success),
            "rho_thin": thin.energy_per_length,
            "rho_analytic": ana.energy_per_length,
            "thin_error": abs(thin.energy_per_length / fe.energy_per_length - 1),
            "analytic_error": abs(ana.energy_per_length / fe.energy_per_length - 1),
            "k_measured": abs(thin.energy_per_length - fe.energy_per_length)
            / thin.extra["energy_s40"] / math.sqrt(tr),
            "thin_bound": bounds["thin"], "analytic_bound": bounds["analytic"],
        })
    lines = ["## Model errors against full FE (evidence for `auto`)", "",
             f"Full FE at tolerance {fe_tolerance:g} on R0 = 1; errors relative to FE; the bounds are "
             "`ridge.model_error_estimate` (what `auto` uses). k = |rho_thin - rho_fe| / rho_S40 / sqrt(t/R0).", "",
             "| set | t/R0 | alpha/pi | FE estimate | thin error | thin bound | k | analytic error | analytic bound |",
             "|---|---|---|---|---|---|---|---|---|"]

    def pct(v):
        return "outside validity" if not math.isfinite(v) else f"{v:.2%}"
    for r in rows:
        fe_note = f"{r['fe_error_estimate']:.1e}" + ("" if r["fe_success"] else " (FE failed)")
        lines.append(f"| {r['set']} | {r['t_over_r']:.3g} | ({r['alpha_over_pi'][0]:.3g}, {r['alpha_over_pi'][1]:.3g}) "
                     f"| {fe_note} | {r['thin_error']:.2%} | {pct(r['thin_bound'])} | {r['k_measured']:.3f} "
                     f"| {r['analytic_error']:.2%} | {pct(r['analytic_bound'])} |")
    lines.append("")
    for kind in ("grid", "random"):
        usable = [r for r in rows if r["set"] == kind and r["fe_error_estimate"] < 1e-3]
        held = sum(r["thin_error"] <= r["thin_bound"] + 2 * r["fe_error_estimate"] for r in usable)
        held_a = sum(r["analytic_error"] <= r["analytic_bound"] + 2 * r["fe_error_estimate"] for r in usable)
        total = sum(r["set"] == kind for r in rows)
        lines.append(f"Bounds hold on the {kind} set (within twice the FE estimate; {len(usable)} of {total} "
                     f"geometries where FE's own estimate is below 1e-3): thin {held}/{len(usable)}, "
                     f"analytic {held_a}/{len(usable)}.")
    lines.append("")
    return "\n".join(lines), rows
