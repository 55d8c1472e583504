"""Ridge blunting models (S24–S41): analytic S37/S38, thin S40 BVP, model chooser.

Every formula is checked against an independent computation: a direct numerical minimisation of
the same functional (S34, S40), brute-force sampling, numerical differentiation, or the literal
fourth-order S41.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.optimize import minimize

from icfprint.predict import ridge
from icfprint.predict.ridge import (
    analytic_ridge_batch, blunting_length, gauss_bonnet_energy, relax_ridge_analytic,
    relax_ridge_thin, ridge_energy_scale, s37_delta_r, s37_max_slope, s37_slope, s38_energy,
    solve_thin_dimensionless,
)

PI = math.pi
FIG_S5 = dict(radius_mm=1.0, thickness_mm=0.01, alpha=(0.3 * PI, 0.4 * PI))
FIG_S7 = dict(radius_mm=2.0, thickness_mm=0.01, alpha=(0.115 * PI, 0.115 * PI))


# ----------------------------------------------------------------------------------------------
# analytic model
# ----------------------------------------------------------------------------------------------
def _minimise_s34_directly(r0, t, a1, a2, h_over_f, half_width_f=12.0):
    """Minimise the discretised S34 energy over nodal R (quadratic: one linear solve).

    Bending uses the second difference of the TOTAL slice R = Rbar + ΔR, so the kink of Rbar
    (S24) enters as data, not through the S37 jump condition.
    """
    f = math.sqrt(2 * r0 * t / 3)
    d, y = t**3 / 3, 3 * t
    n_half = int(round(half_width_f / h_over_f))
    h = f * h_over_f
    s = h * np.arange(-n_half, n_half + 1)
    rbar = np.where(s >= 0, r0 - s * math.cos(a1), r0 + s * math.cos(a2))
    n = s.size
    # unknowns: ΔR at interior nodes (ΔR = 0 at the clamped ends, far outside the ridge)
    second = np.zeros((n - 2, n))
    for i in range(n - 2):
        second[i, i:i + 3] = (1.0, -2.0, 1.0)
    second /= h**2
    # energy = sum h Y ΔR^2/(2 R0^2) + sum h D (second @ (rbar + ΔR))^2 / 2
    a_bend = second[:, 1:-1]
    b_bend = second @ rbar
    lhs = h * y / r0**2 * np.eye(n - 2) + h * d * a_bend.T @ a_bend
    rhs = -h * d * a_bend.T @ b_bend
    d_r = np.zeros(n)
    d_r[1:-1] = np.linalg.solve(lhs, rhs)
    energy = h * y / (2 * r0**2) * np.sum(d_r**2) + h * d / 2 * np.sum((second @ (rbar + d_r))**2)
    return s, d_r, energy


@pytest.mark.parametrize("a1, a2", [(0.3 * PI, 0.4 * PI), (0.45 * PI, 0.25 * PI), (0.7 * PI, 0.6 * PI)])
def test_s37_s38_minimise_s34(a1, a2):
    r0, t = 1.0, 0.01
    f = blunting_length(r0, t)
    # two resolutions: the discrete energy converges as h^2, so Richardson gives O(h^4)
    s1, dr1, e1 = _minimise_s34_directly(r0, t, a1, a2, 0.05)
    s2, dr2, e2 = _minimise_s34_directly(r0, t, a1, a2, 0.025)
    e_extrapolated = (4 * e2 - e1) / 3
    # S38: relative 1e-4 is ~100x the extrapolated discretisation error (h/f = 0.025, ±12 f domain
    # truncation ~ exp(-12))
    assert e_extrapolated == pytest.approx(float(s38_energy(r0, t, a1, a2)), rel=1e-4)
    # S37 profile: pointwise error of the h/f = 0.025 minimiser is O(h^2) ~ 1e-3 of the amplitude f/4
    amplitude = abs(math.cos(a1) + math.cos(a2)) * f / 4
    assert np.max(np.abs(dr2 - s37_delta_r(s2, radius_mm=r0, thickness_mm=t, alpha1=a1, alpha2=a2))) < 2e-3 * amplitude


def test_s38_is_the_s34_energy_of_the_s37_profile():
    r0, t, a1, a2 = 1.5, 0.003, 0.35 * PI, 0.2 * PI
    d, y = t**3 / 3, 3 * t
    f = float(blunting_length(r0, t))
    kw = dict(radius_mm=r0, thickness_mm=t, alpha1=a1, alpha2=a2)

    def density(s):
        # ΔR'' by a central difference of the closed form (h = 1e-4 f: truncation ~1e-8 relative)
        h = 1e-4 * f
        d2 = (s37_delta_r(s + h, **kw) - 2 * s37_delta_r(s, **kw) + s37_delta_r(s - h, **kw)) / h**2
        return y * s37_delta_r(s, **kw) ** 2 / (2 * r0**2) + d * d2**2 / 2

    energy = quad(density, 0, 40 * f, limit=200)[0] + quad(density, -40 * f, 0, limit=200)[0]
    # quadrature ~1e-10, finite-difference noise ~1e-6 relative
    assert energy == pytest.approx(float(s38_energy(r0, t, a1, a2)), rel=1e-5)


def test_blunting_length_definition():
    # f = (4 R0^2 D / Y)^(1/4) with D = t^3/3, Y = 3t, computed literally
    r0, t = 2.0, 0.01
    assert float(blunting_length(r0, t)) == pytest.approx((4 * r0**2 * (t**3 / 3) / (3 * t)) ** 0.25, rel=1e-14)


@given(st.floats(0.02 * PI, 0.98 * PI), st.floats(0.02 * PI, 0.98 * PI))
@settings(max_examples=40, deadline=None)
def test_s37_max_slope_matches_brute_force(a1, a2):
    kw = dict(radius_mm=1.0, thickness_mm=0.01, alpha1=a1, alpha2=a2)
    f = float(blunting_length(1.0, 0.01))
    s = np.linspace(-15 * f, 15 * f, 300_001)
    brute = np.max(np.abs(s37_slope(s, **kw)))
    # grid spacing 1e-4 f: the sampled maximum misses the true one by O(spacing^2) ~ 1e-8
    assert float(s37_max_slope(a1, a2)) == pytest.approx(brute, abs=1e-7)


def test_s37_slope_is_derivative_of_profile_and_continuous():
    kw = dict(radius_mm=1.0, thickness_mm=0.01, alpha1=0.3 * PI, alpha2=0.4 * PI)
    f = float(blunting_length(1.0, 0.01))
    s = np.linspace(-6 * f, 6 * f, 2001)
    rbar = np.where(s >= 0, 1.0 - s * math.cos(0.3 * PI), 1.0 + s * math.cos(0.4 * PI))
    r = rbar + s37_delta_r(s, **kw)
    numeric = np.gradient(r, s)
    # second-order differences, h = 0.006 f: error ~1e-5 (one-sided at the ends excluded)
    assert np.max(np.abs(numeric[1:-1] - s37_slope(s, **kw)[1:-1])) < 1e-4
    # R' continuous at the ridge: ΔR' jump cancels the reference kink
    left, right = s37_slope(np.array([-1e-12, 1e-12]), **kw)
    assert left == pytest.approx(right, abs=1e-9)


def test_analytic_admissible_edge_symmetric():
    # symmetric edge of S6a: cos a (1 - G_MIN) = 1 with G_MIN the minimum of exp(-x) cos x;
    # find the edge by bisection on brute-force sampled slopes (independent of s37_max_slope)
    f = float(blunting_length(1.0, 0.01))
    s = np.linspace(-12 * f, 12 * f, 200_001)
    lo, hi = 0.05 * PI, 0.2 * PI
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        slope = np.max(np.abs(s37_slope(s, radius_mm=1.0, thickness_mm=0.01, alpha1=mid, alpha2=mid)))
        lo, hi = (mid, hi) if slope >= 1 else (lo, mid)
    edge = 0.5 * (lo + hi)
    # by hand: cos a (1 + exp(-3 pi/4)/sqrt 2) = 1 gives a = 0.1133 pi, just below Fig S7 (0.115 pi)
    assert edge / PI == pytest.approx(0.1133, abs=3e-4)
    assert not relax_ridge_analytic(radius_mm=1, thickness_mm=0.01, alpha=(0.99 * edge,) * 2).valid
    near = relax_ridge_analytic(radius_mm=1, thickness_mm=0.01, alpha=(1.01 * edge,) * 2)
    assert near.valid and "near the edge" in near.validity_note
    s7 = relax_ridge_analytic(**FIG_S7)
    assert s7.valid and "near the edge" in s7.validity_note
    assert not relax_ridge_analytic(radius_mm=1, thickness_mm=0.01, alpha=(0.1 * PI, 0.1 * PI)).valid


def test_analytic_profile_is_an_arclength_curve_matching_the_cones():
    res = relax_ridge_analytic(**FIG_S5, n_points=4001)
    s = res.s_mm
    a1, a2 = FIG_S5["alpha"]
    rbar = np.where(s >= 0, 1.0 - s * math.cos(a1), 1.0 + s * math.cos(a2))
    r_total = rbar + res.dR_mm
    dr, dz = np.gradient(r_total, s), np.gradient(res.Z_mm, s)
    # unit speed (S6a's Z = int sqrt(1 - R'^2)); nonuniform second-order differences ~1e-4
    assert np.max(np.abs(np.hypot(dr, dz)[1:-1] - 1)) < 1e-3
    # far field: the slice is parallel to the reference cones, rising on flank 1, falling on flank 2
    assert dz[-2] == pytest.approx(math.sin(a1), abs=1e-3)
    assert dz[1] == pytest.approx(math.sin(a2), abs=1e-3)
    assert res.Z_mm[0] < 0 < res.Z_mm[-1]
    # Z convention shared with the FE model: the flank-1 end sits on its cone
    assert res.Z_mm[-1] == pytest.approx(s[-1] * math.sin(a1), rel=1e-12)
    # and the blunted slice lies inside the wedge: below the reference at the ridge
    assert res.Z_mm[np.argmin(np.abs(s))] < 0.0 or res.dR_mm[np.argmin(np.abs(s))] < 0.0


def test_analytic_batch_is_vectorised_and_matches_scalar():
    rng = np.random.default_rng(4)
    r0 = rng.uniform(0.5, 3, 10_000)
    t = rng.uniform(1e-4, 0.02, 10_000)
    a1, a2 = rng.uniform(0.05, 0.95, (2, 10_000)) * PI
    batch = analytic_ridge_batch(r0, t, a1, a2)
    assert batch["energy_per_length"].shape == (10_000,)
    for i in (0, 17, 9999):
        single = relax_ridge_analytic(radius_mm=r0[i], thickness_mm=t[i], alpha=(a1[i], a2[i]))
        assert single.energy_per_length == pytest.approx(batch["energy_per_length"][i], rel=1e-13)
        assert single.valid == bool(batch["valid"][i])


def test_gauss_bonnet_term_is_the_integral_of_kappa1_kappa2():
    # integrate (t^3/6) kappa1 kappa2 2 pi R over the S37 slice numerically, kappa1 = theta',
    # kappa2 = sin(theta)/R (S28 at unit speed), and divide by 2 pi R0
    r0, t, a1, a2 = 1.0, 0.01, 0.3 * PI, 0.4 * PI
    res = relax_ridge_analytic(radius_mm=r0, thickness_mm=t, alpha=(a1, a2), n_points=20001)
    s = res.s_mm
    rbar = np.where(s >= 0, r0 - s * math.cos(a1), r0 + s * math.cos(a2))
    r = rbar + res.dR_mm
    theta = np.unwrap(np.arctan2(np.gradient(res.Z_mm, s), np.gradient(r, s)))
    density = t**3 / 6 * np.gradient(theta, s) * np.sin(theta) / r * 2 * PI * r
    integral = np.sum(0.5 * (density[1:] + density[:-1]) * np.diff(s)) / (2 * PI * r0)
    # the slice ends at 8 f, where theta has relaxed to alpha within exp(-8); differences ~1e-4
    assert integral == pytest.approx(float(gauss_bonnet_energy(r0, t, a1, a2)), rel=2e-3)


# ----------------------------------------------------------------------------------------------
# thin model
# ----------------------------------------------------------------------------------------------
def _minimise_s40_directly(a1, a2, l1, l2, h, start=None):
    """Direct minimisation of the discretised dimensionless S40 energy (SLSQP, one constraint).

    Unknowns: theta at interior nodes (theta = alpha at both clamped ends); u = ΔR/f by marching
    u' = cos(theta) - cos(alpha) from u = 0 at x = -l2 with midpoint theta; constraint u(l1) = 0.
    Energy: trapezoid of 2 u^2 plus sum (dtheta)^2 / (2h). O(h^2).
    """
    x = np.arange(-l2, l1 + 0.5 * h, h)
    cos_alpha = np.where(0.5 * (x[1:] + x[:-1]) > 0, math.cos(PI - a1), math.cos(a2))
    theta_ends = (a2, PI - a1)

    def unpack(z):
        return np.concatenate([[theta_ends[0]], z, [theta_ends[1]]])

    def march(theta):
        mid = 0.5 * (theta[1:] + theta[:-1])
        return np.concatenate([[0.0], np.cumsum(h * (np.cos(mid) - cos_alpha))]), mid

    def energy(z):
        theta = unpack(z)
        u, mid = march(theta)
        w = np.full(u.size, h)
        w[0] = w[-1] = h / 2
        e = np.sum(w * 2 * u**2) + np.sum(np.diff(theta) ** 2) / (2 * h)
        # gradient: du_k/dtheta_j through the midpoints
        g_u = 4 * w * u  # dE/du_k
        tail = np.cumsum(g_u[::-1])[::-1]  # sum_{k >= i} dE/du_k
        d_mid = -h * np.sin(mid) * tail[1:]  # dE/dmid_i (mid_i feeds u_{i+1..})
        g_theta = np.zeros(theta.size)
        g_theta[:-1] += 0.5 * d_mid
        g_theta[1:] += 0.5 * d_mid
        dt = np.diff(theta) / h
        g_theta[:-1] -= dt
        g_theta[1:] += dt
        return e, g_theta[1:-1]

    def constraint(z):
        return march(unpack(z))[0][-1]

    def constraint_jac(z):
        theta = unpack(z)
        mid = 0.5 * (theta[1:] + theta[:-1])
        d_mid = -h * np.sin(mid)
        g = np.zeros(theta.size)
        g[:-1] += 0.5 * d_mid
        g[1:] += 0.5 * d_mid
        return g[1:-1]

    if start is None:
        z0 = np.interp(x[1:-1], [-l2, -1, 1, l1], [a2, a2, PI - a1, PI - a1])
    else:  # a coarser direct solution (x, theta), interpolated
        z0 = np.interp(x[1:-1], *start)
    res = minimize(energy, z0, jac=True, method="SLSQP",
                   constraints=[{"type": "eq", "fun": constraint, "jac": constraint_jac}],
                   options={"maxiter": 500, "ftol": 1e-14})
    assert res.success, res.message
    return res.fun, (x, unpack(res.x))


@pytest.mark.slow
@pytest.mark.parametrize("a1, a2", [(0.3 * PI, 0.4 * PI), (0.12 * PI, 0.3 * PI)])
def test_thin_bvp_matches_direct_minimisation_of_s40(a1, a2):
    l1, l2 = 8.0, 8.0
    j1, coarse = _minimise_s40_directly(a1, a2, l1, l2, 0.2)
    j2, _ = _minimise_s40_directly(a1, a2, l1, l2, 0.1, start=coarse)
    extrapolated = (4 * j2 - j1) / 3
    bvp = solve_thin_dimensionless(a1, a2, l1=l1, l2=l2, bvp_tol=1e-8)
    assert bvp.success
    # the direct minimiser converges as h^2 (the two resolutions differ by ~3x the h = 0.1 error);
    # measured Richardson remainder at h = 0.1 is ~1.5e-5, so 1e-4 is a ~6x margin
    assert abs(j1 - j2) > 3 * abs(j2 - extrapolated) * 0.9
    assert bvp.energy_j == pytest.approx(extrapolated, rel=1e-4)


def test_thin_solution_satisfies_literal_s41():
    a1, a2 = 0.3 * PI, 0.4 * PI
    sol = solve_thin_dimensionless(a1, a2, l1=12.0, l2=12.0, bvp_tol=1e-9)
    assert sol.success
    for side, alpha in ((1.0, PI - a1), (-1.0, a2)):
        x = side * np.linspace(0.05, 6.0, 400)
        theta, omega, q, v = sol.state_at(x)
        # higher derivatives by numerical differentiation of theta' on a fine grid (independent of
        # the first-order structure): h = 0.001, central differences
        xx = side * np.linspace(0.0, 6.5, 6501)
        om_fine = sol.state_at(xx)[1]
        d1 = np.gradient(om_fine, xx)
        d2 = np.gradient(d1, xx)
        d3 = np.gradient(d2, xx)
        th2, th3, th4 = (np.interp(x, xx, d) if side > 0 else np.interp(-x, -xx, d) for d in (d1, d2, d3))
        rhs = (4 * (np.cos(theta) - math.cos(alpha)) * np.sin(theta)
               + (th2**2 + 2 * omega * th3) / np.tan(theta)
               - omega**2 * th2 * (1 + np.cos(theta) ** 2) / np.sin(theta) ** 2)
        scale = np.max(np.abs(th4))
        # the interpolant is piecewise cubic: its numerically differentiated third derivative is
        # noisy at the ~1e-3 level of the scale, hence 2e-3
        assert np.max(np.abs(th4 - rhs)) < 2e-3 * scale
        # and the state is self-consistent: theta' is the derivative of theta
        assert np.max(np.abs(np.gradient(sol.state_at(xx)[0], xx)[1:-1] - om_fine[1:-1])) < 1e-5


def test_thin_fig_s5_vs_analytic_about_six_percent():
    # PHYSICS.md: S38 misses the thin/full energy by about 6 % at Fig S5 angles (t -> 0)
    thin = relax_ridge_thin(**FIG_S5, tolerance=1e-8)
    ratio = thin.extra["energy_j"] / (0.25 * (math.cos(0.3 * PI) + math.cos(0.4 * PI)) ** 2)
    assert 1.04 < ratio < 1.08


def test_thin_energy_scaling_and_thickness_extremes():
    # S40 in units of D/f depends on the angles only: same J at t/R0 = 1e-4 and 0.05
    a = (0.25 * PI, 0.35 * PI)
    thin_a = relax_ridge_thin(radius_mm=1.0, thickness_mm=1e-4, alpha=a, tolerance=1e-8)
    thin_b = relax_ridge_thin(radius_mm=1.0, thickness_mm=0.05, alpha=a, tolerance=1e-8)
    assert thin_a.success and thin_b.success
    assert thin_a.extra["energy_j"] == pytest.approx(thin_b.extra["energy_j"], rel=1e-7)
    assert thin_a.valid
    # t/R0 = 0.05: f/R0 = 0.18, the ridge is not small against its radius: flagged, not hidden
    assert not thin_b.valid and "f/R0" in thin_b.validity_note
    assert thin_a.energy_per_length == pytest.approx(
        thin_a.extra["energy_j"] * float(ridge_energy_scale(1.0, 1e-4))
        + float(gauss_bonnet_energy(1.0, 1e-4, *a)), rel=1e-12)
    # profile amplitude scales with f
    assert np.max(np.abs(thin_a.dR_mm)) / thin_a.f_mm == pytest.approx(
        np.max(np.abs(thin_b.dR_mm)) / thin_b.f_mm, rel=1e-4)


@pytest.mark.parametrize("alpha", [(0.1 * PI, 0.1 * PI), (0.05 * PI, 0.05 * PI), (0.03 * PI, 0.3 * PI)])
def test_thin_small_angles_converge_with_long_domain(alpha):
    res = relax_ridge_thin(radius_mm=1.0, thickness_mm=0.01, alpha=alpha, tolerance=1e-6)
    assert res.success and res.error_estimate < 1e-6
    # the domain covers >= 10 decay lengths f/sqrt(sin alpha) per side
    l1, l2 = res.extra["domain_f"]
    assert l1 * math.sqrt(math.sin(alpha[0])) >= 10 and l2 * math.sqrt(math.sin(alpha[1])) >= 10
    # the relaxed slice returns to the cones: ΔR at the ends ~ 0
    assert abs(res.dR_mm[0]) < 1e-6 * res.f_mm and abs(res.dR_mm[-1]) < 1e-6 * res.f_mm


def test_flat_fold_has_no_ridge_energy():
    for model in (relax_ridge_thin, relax_ridge_analytic):
        res = model(radius_mm=1.0, thickness_mm=0.01, alpha=(0.3 * PI, 0.7 * PI))
        assert res.success and abs(res.energy_per_length) < 1e-18
        assert np.max(np.abs(res.dR_mm)) < 1e-15
    # nearly flat: a tiny kink on a slice tilted at theta = a2 from the R axis. Linearising S40 about
    # theta = a2 gives S34 with bending stiffness D/sin^2(a2) (ΔR' = -sin(theta) δtheta), and
    # rho ~ D^(3/4) at fixed Y and kink, so rho_S40/rho_S38 -> sin(a2)^-1.5 (by hand)
    for eps in (1e-3, 1e-2):
        a = (0.3 * PI, 0.7 * PI - eps)
        thin = relax_ridge_thin(radius_mm=1.0, thickness_mm=0.01, alpha=a, tolerance=1e-8)
        ana = relax_ridge_analytic(radius_mm=1.0, thickness_mm=0.01, alpha=a)
        assert thin.success and thin.extra["energy_s40"] > 0
        # the linearisation error is O(eps) relative: 0.5 % at eps = 1e-3 (measured 0.05 %), 1 % at 1e-2
        assert thin.extra["energy_s40"] / ana.extra["energy_s38"] == pytest.approx(
            math.sin(0.7 * PI) ** -1.5, rel=10 * eps if eps > 1e-3 else 5e-3)


def test_asymmetric_fold_profile_is_not_symmetric_in_thin_model():
    a = (0.15 * PI, 0.45 * PI)
    thin = relax_ridge_thin(radius_mm=1.0, thickness_mm=0.01, alpha=a, tolerance=1e-8)
    ana = relax_ridge_analytic(radius_mm=1.0, thickness_mm=0.01, alpha=a)
    s_probe = np.linspace(0.2, 4.0, 20) * thin.f_mm
    right = np.interp(s_probe, thin.s_mm, thin.dR_mm)
    left = np.interp(-s_probe, thin.s_mm, thin.dR_mm)
    amplitude = np.max(np.abs(thin.dR_mm))
    assert np.max(np.abs(right - left)) > 0.05 * amplitude
    ana_right = np.interp(s_probe, ana.s_mm, ana.dR_mm)
    ana_left = np.interp(-s_probe, ana.s_mm, ana.dR_mm)
    assert np.max(np.abs(ana_right - ana_left)) < 1e-12 * amplitude + 1e-3 * amplitude  # interpolation


@pytest.mark.parametrize("alpha", [FIG_S5["alpha"], FIG_S7["alpha"], (0.6 * PI, 0.8 * PI), (0.08 * PI, 0.4 * PI)])
@pytest.mark.parametrize("tolerance", [1e-4, 1e-6])
def test_thin_error_estimate_is_honest(alpha, tolerance):
    res = relax_ridge_thin(radius_mm=1.0, thickness_mm=0.01, alpha=alpha, tolerance=tolerance)
    l1, l2 = res.extra["domain_f"]
    reference = solve_thin_dimensionless(*alpha, l1=l1, l2=l2, bvp_tol=1e-9)
    true_error = abs(res.extra["energy_j"] / reference.energy_j - 1)
    assert res.success
    assert res.error_estimate <= tolerance
    # honest: the estimate bounds the true error (reference at bvp_tol 1e-9 is good to ~1e-11 in
    # energy, measured against 1e-10, hence the floor)
    assert true_error <= res.error_estimate * res.energy_per_length / res.extra["energy_s40"] + 3e-11


def test_thin_solver_failure_is_reported():
    res = relax_ridge_thin(**FIG_S5, tolerance=1e-9, max_nodes=100)
    assert not res.success
    assert "mesh nodes" in res.message and "failed" in res.validity_note
    assert math.isnan(res.energy_per_length) and not res.valid


def test_thin_finite_flanks_flagged():
    res = relax_ridge_thin(**FIG_S5, flank_lengths_mm=(0.2, 5.0))
    assert res.success and not res.valid and "flank 1" in res.validity_note
    assert res.s_mm[-1] == pytest.approx(0.2, rel=1e-9)


@pytest.mark.parametrize("kwargs, match", [
    (dict(radius_mm=-1, thickness_mm=0.01, alpha=(1, 1)), "radius_mm"),
    (dict(radius_mm=1, thickness_mm=0, alpha=(1, 1)), "thickness_mm"),
    (dict(radius_mm=1, thickness_mm=0.01, alpha=(0, 1)), r"alpha\[0\]"),
    (dict(radius_mm=1, thickness_mm=0.01, alpha=(1, 3.2)), r"alpha\[1\]"),
    (dict(radius_mm=1, thickness_mm=0.01, alpha=1.0), "alpha must be a pair"),
    (dict(radius_mm=1, thickness_mm=0.01, alpha=(1, 1), tolerance=0.0), "tolerance"),
    (dict(radius_mm=1, thickness_mm=0.01, alpha=(1, 1), flank_lengths_mm=(1, -1)), "flank_lengths_mm"),
])
def test_bad_input_raises(kwargs, match):
    for model in (relax_ridge_thin, relax_ridge_analytic):
        with pytest.raises(ValueError, match=match):
            model(**kwargs)


# ----------------------------------------------------------------------------------------------
# model chooser and dispatch
# ----------------------------------------------------------------------------------------------
@given(st.floats(0.04 * PI, 0.96 * PI), st.floats(0.04 * PI, 0.96 * PI))
@settings(max_examples=15, deadline=None)
@example(1.736723217463763, 1.567866905127459)  # Gauss-Bonnet cancels J to 8e-5 (a random run found it)
def test_s34_excess_bound_bounds_the_bvp(a1, a2):
    c = math.cos(a1) + math.cos(a2)
    if abs(c) < 1e-3:
        return
    thin = relax_ridge_thin(radius_mm=1.0, thickness_mm=0.01, alpha=(a1, a2), tolerance=1e-6)
    # robustness over the whole angle range: converges and meets the requested tolerance
    assert thin.success and thin.error_estimate <= 1e-6
    excess = thin.extra["energy_j"] / (0.25 * c * c) - 1
    # the bound is exact in the flat limit; 1e-5 covers the BVP error there
    assert excess <= ridge.s34_excess_bound(a1, a2) + 1e-5


def test_thin_meets_its_tolerance_where_gauss_bonnet_nearly_cancels_j():
    # a negative fold whose Gauss-Bonnet term cancels the solved J to 8e-5 of it, where S38's J, which
    # sizes the domain, says 7e-3: the domain must still be long enough for the reported total. The
    # reference is an independent solve on a domain 1.5x longer (truncation error 1e-16 of J by the
    # 5 exp(-2 sqrt(sin a) l) law) at a 100x tighter collocation tolerance, its mesh halved four times
    # (the last halving moves J by 1.8e-12 of it, 2e-8 of the total: 50x under the tolerance)
    a1, a2, tol = 1.736723217463763, 1.567866905127459, 1e-6
    r0, t = 1.0, 0.01
    thin = relax_ridge_thin(radius_mm=r0, thickness_mm=t, alpha=(a1, a2), tolerance=tol)
    assert thin.success and thin.error_estimate <= tol, thin.message
    l1, l2 = (1.5 * length for length in thin.extra["domain_f"])
    level = solve_thin_dimensionless(a1, a2, l1=l1, l2=l2, bvp_tol=1e-6)
    for _ in range(4):
        level = solve_thin_dimensionless(a1, a2, l1=l1, l2=l2, bvp_tol=1e-6, initial=ridge._doubled(level))
    scale = ridge_energy_scale(r0, t)
    reference = scale * level.energy_j + gauss_bonnet_energy(r0, t, a1, a2)
    assert abs(thin.energy_per_length / reference - 1) <= tol


def test_a_failed_longer_domain_keeps_the_shorter_solve_and_its_estimate(monkeypatch):
    # the lengthening above is a second solve; where it fails, the first stands with its honest estimate
    # (above the tolerance) rather than the whole relaxation failing
    a1, a2, tol = 1.736723217463763, 1.567866905127459, 1e-6
    first = relax_ridge_thin(radius_mm=1.0, thickness_mm=0.01, alpha=(a1, a2), tolerance=tol)
    real = ridge.solve_thin_dimensionless
    domains = []

    def fails_when_longer(*args, l1, **kwargs):  # the first solve sets the domain; any longer one fails
        domains.append(l1)
        if l1 > domains[0] + 1e-9:
            return ridge.ThinSolution(success=False, message="forced failure", niter=0, nodes=0,
                                      energy_j=float("nan"), sol=None, l1=l1, l2=kwargs["l2"])
        return real(*args, l1=l1, **kwargs)

    monkeypatch.setattr(ridge, "solve_thin_dimensionless", fails_when_longer)
    kept = relax_ridge_thin(radius_mm=1.0, thickness_mm=0.01, alpha=(a1, a2), tolerance=tol)
    short = domains[0]
    assert first.extra["domain_f"][0] > short  # the lengthening ran (and is what failed here)
    assert kept.success and kept.extra["domain_f"][0] == pytest.approx(short)
    assert tol < kept.error_estimate < 1e-4 and "above the requested tolerance" in kept.message
    assert kept.energy_per_length == pytest.approx(first.energy_per_length, rel=1e-4)


def test_auto_picks_cheapest_adequate_model():
    # nearly cylindrical, thin sheet: the analytic model is good enough
    model, reason = ridge.choose_ridge_model(radius_mm=1.0, thickness_mm=1e-3, alpha=(0.45 * PI, 0.48 * PI))
    assert model == "analytic" and "analytic" in reason
    # Fig S5: S38 misses by ~5 %, the thin model is within its < 2 % bound
    assert ridge.choose_ridge_model(**FIG_S5)[0] == "thin"
    # a looser tolerance admits the analytic model at Fig S5 ...
    assert ridge.choose_ridge_model(**FIG_S5, model_tolerance=0.2)[0] == "analytic"
    # ... but never near the S6a edge, whatever the tolerance (Fig S7: max|R'| = 0.998)
    assert ridge.choose_ridge_model(**FIG_S7, model_tolerance=0.45)[0] != "analytic"
    # thick sheet, finite narrow flanks: only FE
    model, reason = ridge.choose_ridge_model(radius_mm=1.0, thickness_mm=0.05, alpha=FIG_S5["alpha"])
    assert model == "fe" and "f/R0" in reason
    model, reason = ridge.choose_ridge_model(**FIG_S5, flank_lengths_mm=(0.3, 2.0))
    assert model == "fe" and "flank 1" in reason
    # fold angles outside the measured model-error range: FE, whatever the tolerance
    model, reason = ridge.choose_ridge_model(radius_mm=1.0, thickness_mm=1e-3, alpha=(0.01 * PI, 0.4 * PI),
                                             model_tolerance=0.5)
    assert model == "fe" and "measured range" in reason


@given(st.floats(0.03 * PI, 0.97 * PI), st.floats(0.03 * PI, 0.97 * PI), st.floats(-4, -1.3),
       st.floats(0.005, 0.5))
@settings(max_examples=60, deadline=None)
def test_auto_never_uses_analytic_near_its_edge(a1, a2, log_t, model_tolerance):
    model, _ = ridge.choose_ridge_model(radius_mm=1.0, thickness_mm=10**log_t, alpha=(a1, a2),
                                        model_tolerance=model_tolerance)
    if model == "analytic":
        assert float(s37_max_slope(a1, a2)) < ridge.ANALYTIC_SLOPE_MARGIN


def test_relax_ridge_dispatch_and_auto_reason():
    res = ridge.relax_ridge(model="auto", **FIG_S5)
    assert res.model == "thin" and "thin" in res.extra["auto_reason"]
    assert set(res.extra["auto_model_errors"]) == {"analytic", "thin", "fe"}
    analytic = ridge.relax_ridge(model="analytic", **FIG_S5)
    assert analytic.model == "analytic" and "auto_reason" not in analytic.extra
    # every result carries the known model error of the model that ran
    assert analytic.extra["model_error_bound"] == res.extra["auto_model_errors"]["analytic"] > 0.04
    with pytest.raises(ValueError, match="model must be one of"):
        ridge.relax_ridge(model="exact", **FIG_S5)
    with pytest.raises(ValueError, match="model_tolerance"):
        ridge.relax_ridge(model="auto", **FIG_S5, model_tolerance=1.5)


# ----------------------------------------------------------------------------------------------
# cross-model agreement with the full FE model (icfprint.predict.ridge_fe)
# ----------------------------------------------------------------------------------------------
def _fe():
    return pytest.importorskip("icfprint.predict.ridge_fe", reason="full FE model not available yet")


def test_thin_vs_fe_fig_s5_within_one_percent():
    fe = _fe().relax_ridge_fe(**FIG_S5, tolerance=1e-5)
    thin = relax_ridge_thin(**FIG_S5, tolerance=1e-8)
    # PHYSICS.md: < 1 % at Fig S5 (measured +0.66 %); FE numerical error 1e-5 is negligible
    assert thin.energy_per_length == pytest.approx(fe.energy_per_length, rel=0.01)
    # the profiles agree too: max |ΔR| difference (measured 1.5 % of the blunting amplitude)
    d_fe = np.interp(thin.s_mm, fe.s_mm, fe.dR_mm)
    assert np.max(np.abs(thin.dR_mm - d_fe)) < 0.03 * np.max(np.abs(fe.dR_mm))


def test_thin_vs_fe_fig_s7_within_two_percent():
    fe = _fe().relax_ridge_fe(**FIG_S7, tolerance=1e-5)
    thin = relax_ridge_thin(**FIG_S7, tolerance=1e-8)
    assert thin.energy_per_length == pytest.approx(fe.energy_per_length, rel=0.02)  # measured +1.8 %
    # Fig S7: the thin (ODE) profile follows the full relaxation (measured max deviation 1.8 % of
    # the amplitude), the analytic one does not (12 %), as in Fig S7 of the paper
    d_fe = np.interp(thin.s_mm, fe.s_mm, fe.dR_mm)
    amplitude = np.max(np.abs(fe.dR_mm))
    assert np.max(np.abs(thin.dR_mm - d_fe)) < 0.05 * amplitude
    ana_profile = relax_ridge_analytic(**FIG_S7)
    d_fe_a = np.interp(ana_profile.s_mm, fe.s_mm, fe.dR_mm)
    assert np.max(np.abs(ana_profile.dR_mm - d_fe_a)) > 0.1 * amplitude
    # the analytic S38 (+ Gauss–Bonnet) misses by ~21 % here: inside its stated (large) bound
    analytic = relax_ridge_analytic(**FIG_S7)
    bound = ridge.model_error_estimate(**FIG_S7)["analytic"]
    assert abs(analytic.energy_per_length / fe.energy_per_length - 1) <= bound


@pytest.mark.slow
def test_thin_converges_to_fe_as_t_goes_to_zero():
    fe_mod = _fe()
    errors = []
    for t in (1e-2, 1e-3, 1e-4):
        kw = dict(radius_mm=1.0, thickness_mm=t, alpha=FIG_S5["alpha"])
        fe = fe_mod.relax_ridge_fe(**kw, tolerance=1e-5)
        thin = relax_ridge_thin(**kw, tolerance=1e-8)
        errors.append(abs(thin.energy_per_length / fe.energy_per_length - 1))
    # measured 0.66 %, 0.31 %, 0.11 %: at least a factor 1.8 per decade (sqrt(10) asymptotically)
    assert errors[0] > 1.8 * errors[1] > 1.8**2 * errors[2]


@pytest.mark.parametrize("r0, t, alpha", [
    (1.0, 0.01, (0.15 * PI, 0.45 * PI)),   # asymmetric positive
    (1.0, 0.003, (0.7 * PI, 0.85 * PI)),   # negative fold (Gauss–Bonnet term negative)
    (3.0, 0.02, (0.1 * PI, 0.1 * PI)),     # small angles, R0 != 1
    (1.0, 0.03, (0.35 * PI, 0.55 * PI)),   # thickest of the measured range
])
def test_model_error_bounds_hold_against_fe(r0, t, alpha):
    fe = _fe().relax_ridge_fe(radius_mm=r0, thickness_mm=t, alpha=alpha, tolerance=1e-4)
    # FE may stop just above its 1e-4 target; its estimate enters the slack below
    assert fe.error_estimate < 1e-3, fe.message
    slack = 2 * fe.error_estimate
    bounds = ridge.model_error_estimate(radius_mm=r0, thickness_mm=t, alpha=alpha)
    thin = relax_ridge_thin(radius_mm=r0, thickness_mm=t, alpha=alpha, tolerance=1e-7)
    analytic = relax_ridge_analytic(radius_mm=r0, thickness_mm=t, alpha=alpha)
    # FE's own numerical error (twice its estimate) is added to the bound
    assert abs(thin.energy_per_length / fe.energy_per_length - 1) <= bounds["thin"] + slack
    assert abs(analytic.energy_per_length / fe.energy_per_length - 1) <= bounds["analytic"] + slack


def test_thin_bvp_energy_converges_at_fourth_order():
    # the Richardson estimate assumes err ~ h^4 (Lobatto IIIA collocation of solve_bvp, energy carried
    # as an ODE); halve every interval repeatedly on a fixed mesh and compare successive differences
    a1, a2 = 0.25 * PI, 0.45 * PI
    levels = [solve_thin_dimensionless(a1, a2, l1=20.0, l2=20.0, bvp_tol=1e-4)]
    for _ in range(3):
        levels.append(solve_thin_dimensionless(a1, a2, l1=20.0, l2=20.0, bvp_tol=1e-4,
                                               initial=ridge._doubled(levels[-1])))
    nodes = [lv.nodes for lv in levels]
    assert all(b == 2 * a - 1 for a, b in zip(nodes, nodes[1:]))  # pure halving, no adaptive nodes
    e = [lv.energy_j for lv in levels]
    ratios = [(e[i] - e[i + 1]) / (e[i + 1] - e[i + 2]) for i in range(2)]
    # the first coarse mesh (61 nodes) is pre-asymptotic; from 121 nodes on h^4 gives 16 (measured
    # 15.99 and 16.00); the band allows for round-off in the last difference
    assert 14.0 < ratios[-1] < 18.0


@given(st.floats(0.02 * PI, 0.98 * PI), st.floats(0.02 * PI, 0.98 * PI), st.floats(-5, -1.6),
       st.floats(-7, -2), st.one_of(st.none(), st.tuples(st.floats(0.01, 10), st.floats(0.01, 10))))
@settings(max_examples=12, deadline=None)
# found by hypothesis: a fold near pi beside a 0.19 f clamped flank, whose truncation of the long flank
# the exponential law under-estimated 1e5-fold (now checked by a longer-domain solve, capped at the flank)
@example(a1=3.078125, a2=2.0, log_t=-2.0, log_tol=-3.0, flanks=(4.0, 0.015625))
@example(a1=3.0625, a2=2.0, log_t=-2.0, log_tol=-2.0, flanks=(3.0, 0.015625))
@example(a1=3.078125, a2=2.0, log_t=-2.0, log_tol=-3.0, flanks=(5.0, 0.015625))  # needs two lengthenings
def test_thin_meets_tolerance_honestly_anywhere(a1, a2, log_t, log_tol, flanks):
    kw = dict(radius_mm=1.0, thickness_mm=10**log_t, alpha=(a1, a2), flank_lengths_mm=flanks)
    res = relax_ridge_thin(**kw, tolerance=10**log_tol)
    assert res.success and res.error_estimate <= 10**log_tol
    if abs(math.cos(a1) + math.cos(a2)) < 1e-12:
        return
    finer = relax_ridge_thin(**kw, tolerance=1e-9)
    true_error = abs(res.energy_per_length / finer.energy_per_length - 1)
    # against a much finer solve (whose own error is <= 1e-9 by its estimate): the requested
    # tolerance is met, and the estimate is honest within a factor 2 (it is an estimate, not a
    # proof: far below the tolerance, at ~1e-10, pre-asymptotic meshes make it ~1.7x optimistic)
    assert true_error <= 10**log_tol
    assert true_error <= 2 * res.error_estimate + 2 * finer.error_estimate + 1e-12


def test_relax_ridge_flat_flank_is_relaxed_near_it_and_flagged():
    # the equilibrium bound kappa >= max|kappa_g| can fold a flank flat: alpha = 0 exactly
    res = ridge.relax_ridge(model="thin", radius_mm=1.0, thickness_mm=0.01, alpha=(0.0, 0.4 * PI))
    assert res.success and not res.valid and "folded flat" in res.validity_note
    assert res.extra["alpha_used"][0] == ridge.FLAT_FLANK_ALPHA
    # the alpha -> 0 limit exists and is approached linearly (measured: rho changes by ~0.45 % per
    # 0.01 rad near 0), so FLAT_FLANK_ALPHA = 0.01 is within ~0.5 % of the flat flank; 2 x that step
    near = relax_ridge_thin(radius_mm=1.0, thickness_mm=0.01, alpha=(0.02, 0.4 * PI))
    assert res.energy_per_length == pytest.approx(near.energy_per_length, rel=1e-2)
    assert res.energy_per_length != near.energy_per_length
    with pytest.raises(ValueError, match=r"alpha\[0\]"):
        ridge.relax_ridge(model="thin", radius_mm=1.0, thickness_mm=0.01, alpha=(-0.5, 0.4 * PI))


@pytest.mark.parametrize("t, flanks, valid", [(0.01, None, True), (0.12, None, False), (0.01, (0.1, 5.0), False)])
def test_analytic_and_thin_models_share_the_thin_sheet_validity(t, flanks, valid):
    """Both models take f = sqrt(2 R0 t / 3) small against R0 (f/R0 <= 0.15) and flanks of at least 5
    decay lengths f / sqrt(sin alpha). Here R0 = 1: t = 0.12 gives f/R0 = 0.283, and a 0.1 mm flank is
    under 5 f / sqrt(sin 0.3 pi) = 0.45 mm. The analytic model checked only S6a and called such ridges
    valid (user audit: the default S+ fold, f/R0 = 0.27, where thin and fe said not)."""
    alpha = (0.3 * math.pi, 0.4 * math.pi)
    f = math.sqrt(2.0 * t / 3.0)
    assert (f <= 0.15 and (flanks is None or min(flanks) >= 5 * f / math.sqrt(math.sin(alpha[0])))) == valid
    for relax in (relax_ridge_analytic, relax_ridge_thin):
        result = relax(radius_mm=1.0, thickness_mm=t, alpha=alpha, flank_lengths_mm=flanks)
        assert result.valid == valid, (relax.__name__, result.validity_note)
        assert ("use fe" in result.validity_note) == (not valid)
        assert "model_error_bound" in result.validity_note or not valid


@pytest.mark.parametrize("alpha_over_pi", [0.07, 0.1, 0.115, 0.2, 0.3, 0.7])
def test_auto_never_picks_a_thin_sheet_model_that_calls_itself_invalid_at_the_flank_limit(alpha_over_pi):
    """The chooser and the models' validity compared the flank with 5 decay lengths f / sqrt(sin alpha)
    in two forms that round differently: at exactly that length auto picked analytic, whose result then
    reported itself invalid (23 of 199 angles: review). Flanks at the limit and a hair either side."""
    from icfprint.predict.ridge import choose_ridge_model, relax_ridge

    r0, t = 1.0, 0.01
    a = alpha_over_pi * math.pi
    limit = 5.0 * (blunting_length(r0, t) / math.sqrt(math.sin(a)))
    for flank in (limit * (1 - 1e-12), limit, limit * (1 + 1e-12)):
        # a loose model tolerance, so that the thin-sheet models are chosen wherever they hold
        model, _ = choose_ridge_model(radius_mm=r0, thickness_mm=t, alpha=(a, a), flank_lengths_mm=(flank, flank),
                                      model_tolerance=0.9)
        if model != "fe":
            result = relax_ridge(model=model, radius_mm=r0, thickness_mm=t, alpha=(a, a),
                                 flank_lengths_mm=(flank, flank))
            assert result.valid, (model, flank / limit, result.validity_note)


@pytest.mark.parametrize("alpha_deg, thin_valid", [(1.0, False), (8.0, False), (10.0, True), (20.0, True),
                                                   (170.0, True)])
def test_a_thin_sheet_ridge_must_decay_before_its_flank_reaches_the_cone_axis(alpha_deg, thin_valid):
    """Review: at fold angles of 1 deg on a 1 mm cone (t = 0.01 mm, f = sqrt(2 R0 t / 3) = 0.0816 mm) the
    thin model called itself valid, its profile decaying over 9 mm, while 'auto' chose fe (outside the
    thin model's measured range), whose domain stops 0.9 R0 / cos alpha short of the axis, and called
    itself invalid: two answers 4.5 % apart. A flank running inwards reaches the axis after R0 / cos
    alpha; the thin and analytic models now need the 5 decay lengths f / sqrt(sin alpha) within it, as
    within a finite flank. Independently: 5 f / sqrt(sin a) < 1 / cos a holds from a = 9.34 deg (the
    bisection below) and for every a > 90 deg (the flank runs outwards)."""
    f = math.sqrt(2.0 * 1.0 * 0.01 / 3.0)
    lo, hi = math.radians(1.0), math.radians(45.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if 5.0 * f / math.sqrt(math.sin(mid)) > 1.0 / math.cos(mid) else (lo, mid)
    assert math.degrees(hi) == pytest.approx(9.34, abs=0.01)
    a = math.radians(alpha_deg)
    thin = ridge.relax_ridge(model="thin", radius_mm=1.0, thickness_mm=0.01, alpha=(a, a))
    assert thin.valid is thin_valid and ("reaches the cone's axis" in thin.validity_note) is (not thin_valid)
    if not thin_valid:
        model, reason = ridge.choose_ridge_model(radius_mm=1.0, thickness_mm=0.01, alpha=(a, a))
        assert model == "fe" and "reaches the cone's axis" in reason
