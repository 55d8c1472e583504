"""Constant-width bending (``icfprint.slicer.bend``): the least squares against an independent
minimiser, what it must leave alone, its turn budget, and what it buys on a splayed fold."""
from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sparse
import pytest
from scipy.optimize import minimize

from icfprint import director as D
from icfprint.folds import fold_template
from icfprint.materials import PRESETS
from icfprint.slicer import SliceSettings, slice_field, slice_layer, slice_quality
from icfprint.slicer import bend
from icfprint.slicer.bend import BEND_PRIOR, bend_auto_max_deg, bend_lines, bend_shifts
from icfprint.slicer.grid import sample_field

SPACING = 0.2


def _grid(field):
    return sample_field(field, cell_mm=SPACING / 4, margin_mm=0.4)


def _lines_the_bend_receives(field, grid):
    """The traced lines as slice_layer hands them to bend_shifts (densified, tiny segments dropped)."""
    captured = {}
    original = bend.bend_shifts

    def spy(lines, grid, **kw):
        captured["lines"] = lines
        return original(lines, grid, **kw)

    bend.bend_shifts = spy
    try:
        slice_layer(field, SliceSettings(), grid=grid)
    finally:
        bend.bend_shifts = original
    return captured["lines"]


def _horizontal_lines(ys, length=4.0, step=0.1):
    x = np.linspace(0.0, length, int(round(length / step)) + 1)
    return [np.column_stack([x, np.full_like(x, y)]) for y in ys]


def test_shifts_of_three_parallel_lines_match_an_independent_minimisation():
    """Three straight lines 1 mm from the long edges (beyond the fit's two-spacing reach, so only the
    seams between them count), the middle one eps too high. Written out by hand, the energy of constant
    shifts (d0, d1, d2) is: at each of the 41 x positions, the seam (0, 1) twice (seen from either line)
    and the seam (1, 2) twice, plus the prior on every vertex; the turn terms vanish for constant
    shifts. scipy's minimiser on that energy must give the fit's shifts, to the CG tolerance (1e-3 of
    the residual: < 1 um here)."""
    eps = 0.03
    ys = (1.0, 1.2 + eps, 1.4)
    field = D.uniform(shape=D.rect(size_mm=(4.0, 2.4)), angle_rad=0.0)
    lines = _horizontal_lines(ys)
    shifts = bend_shifts(lines, _grid(field), spacing=SPACING, line_width=0.2, max_mean_turn_deg=45.0)
    n = len(lines[0])

    def energy(d):
        y = np.array(ys) + d
        return n * (2 * (y[1] - y[0] - SPACING) ** 2 + 2 * (y[2] - y[1] - SPACING) ** 2
                    + BEND_PRIOR ** 2 * np.sum(d ** 2))

    expected = minimize(energy, np.zeros(3), method="BFGS", options={"gtol": 1e-12}).x
    for d, e in zip(shifts, expected):
        assert np.ptp(d) < 1e-6  # straight lines stay straight: constant shifts
        assert d.mean() == pytest.approx(e, abs=1e-6)
    # and the fit does what it is for: the middle line comes down, the outer ones follow a little
    assert shifts[1].mean() < -0.4 * eps and abs(shifts[0].mean()) < 0.5 * eps


def test_evenly_spaced_lines_in_a_uniform_strip_are_not_moved():
    """Lines a spacing apart with their outer band sides on the edges: every residual is zero, so
    nothing moves (to the CG tolerance)."""
    field = D.uniform(shape=D.rect(size_mm=(4.0, 1.0)), angle_rad=0.0)
    lines = _horizontal_lines((0.1, 0.3, 0.5, 0.7, 0.9))
    bent = bend_lines(lines, _grid(field), spacing=SPACING, line_width=0.2, max_mean_turn_deg=1.0, min_path=1.0)
    for a, b in zip(lines, bent):
        assert np.abs(a - b).max() < 1e-6


@pytest.mark.parametrize("angle_deg", [16.0, 27.0625, 63.0])
def test_a_uniform_field_stays_nearly_straight(angle_deg):
    """Straight lines in a uniform field meet the edges at an angle; their ends are not spacing
    defects. Edge equations only where a line runs within 15 deg of the edge, and no seam past a
    neighbour's end: a 1 x 3 mm rectangle at 27 deg drifted sideways (spill 4.8 -> 7.2 %) and one at
    16 deg bent 0.6 deg before; now measured 0.0 and 0.08 deg."""
    field = D.uniform(shape=D.rect(size_mm=(3.0, 1.0)), angle_rad=math.radians(angle_deg))
    q = slice_quality(slice_field(field, SliceSettings()), field)
    assert q["angle_error_deg"] < 0.2


def _exact_turns(field, line):
    """Per segment of ``line``: its length, normal, and g = d psi / d n by central differences of the exact
    field at 0.01 mm (not the fit's grid), capped as the fit caps it."""
    seg = np.diff(line, axis=0)
    L = np.linalg.norm(seg, axis=1)
    normal = np.stack([-seg[:, 1], seg[:, 0]], axis=1) / L[:, None]
    mid = 0.5 * (line[1:] + line[:-1])
    h = 0.01
    up, down = field.angle(*(mid + h * normal).T), field.angle(*(mid - h * normal).T)
    g = (np.mod(up - down + 0.5 * np.pi, np.pi) - 0.5 * np.pi) / (2 * h)
    return L, np.clip(g, -1.0 / (0.25 * SPACING), 1.0 / (0.25 * SPACING))


def _exact_splay_turn_deg(field, lines):
    """``bend.splay_turn`` of ``lines`` recomputed with the exact field's g (``_exact_turns``): the
    length-weighted mean of spacing |g| / 2, capped at a quarter turn per segment, in degrees."""
    turn = length = 0.0
    for line in lines:
        L, g = _exact_turns(field, line)
        turn += float(np.minimum(0.5 * SPACING * np.abs(g), 0.25 * np.pi) @ L)
        length += float(L.sum())
    return math.degrees(turn / length)


def _mean_added_turn_deg(field, grid, lines, budget):
    """The length-weighted mean angle the fit's shifts add to the director: per segment its own turn less
    the director's turn across the move, with the exact field's g."""
    d = np.concatenate(bend_shifts(lines, grid, spacing=SPACING, line_width=0.2, max_mean_turn_deg=budget))
    total = length = 0.0
    start = 0
    for line in lines:
        L, g = _exact_turns(field, line)
        dl = d[start:start + len(line)]
        added = np.diff(dl) / L - g * 0.5 * (dl[1:] + dl[:-1])
        total += float(np.abs(added) @ L)
        length += float(L.sum())
        start += len(line)
    return math.degrees(total / length)


def test_the_mean_turn_stays_within_the_budget():
    """The weight is raised while the length-weighted mean added director error exceeds the budget: on
    the arc strip (the most splayed bench pattern) an unlimited fit adds more than 1 deg on average.
    Measured here with the exact director (not the fit's grid), to within 5 % of the budget."""
    field = D.arc_strip(length_mm=10.0, width_mm=2.0)
    grid = _grid(field)
    lines = _lines_the_bend_receives(field, grid)

    def mean_turn_deg(budget):
        return _mean_added_turn_deg(field, grid, lines, budget)

    turns = {budget: mean_turn_deg(budget) for budget in (0.5, 1.0, 3.0, 45.0)}
    assert turns[45.0] > 1.0
    for budget in (0.5, 1.0, 3.0):
        assert turns[budget] <= 1.05 * budget
    # every budget is used to its top tenth: a larger one because the search starts lower for it
    # (start_weight; from the default's 0.5 mm/rad a 3 deg budget bent no more than about 1.5 deg), a
    # smaller one because it starts at 0.5 and is raised (started higher, 0.2 deg was used to 0.135)
    for budget in (0.5, 1.0, 3.0):
        assert turns[budget] > 0.9 * budget, budget


@pytest.mark.parametrize("make", [lambda: D.arc_strip(length_mm=10.0, width_mm=2.0),
                                  lambda: D.radial(shape=D.disk(radius_mm=5.0))], ids=["arc 10x2", "radial r5"])
def test_the_default_budget_is_the_share_of_the_splay_turn_it_states(make):
    """Unset, the budget is 0.9 x the turn the splay asks of the traced lines (``splay_turn``), here
    recomputed from the exact field: spacing |g| / 2, length-weighted (arc strip about 2.6 deg, radial disk
    2.2). The fit must spend it, as a given budget, to within its top tenth and 5 % over (the search's
    stopping rule; the raster of the grid against the exact field)."""
    from icfprint.slicer.bend import BEND_SPLAY_SHARE

    field = make()
    grid = _grid(field)
    lines = _lines_the_bend_receives(field, grid)
    expected = BEND_SPLAY_SHARE * _exact_splay_turn_deg(field, lines)
    assert 0.8 < expected < bend_auto_max_deg()  # within the bounds: the share is what sets it
    spent = _mean_added_turn_deg(field, grid, lines, None)
    assert 0.9 * expected < spent < 1.05 * expected


def test_bending_trades_director_error_for_even_spacing_on_a_splayed_fold():
    """The S- fold (6.5 x 16 mm): unbent 96.5 / 13.9 / 0.72, bent 98.4 / 10.7 / 1.17 (coverage % /
    overlap % / error deg, measured; 94.8 / 11.4 / 0.70 and 98.2 / 9.7 / 1.46 when the bend came). Bending
    must buy at least 1.5 % coverage and 1 % overlap (a quarter under what it buys), and cost no more
    director error than its 1 deg budget plus 0.2 (the raster's mean over pixels is not the fit's mean
    over segment length)."""
    field = fold_template(fold_type="S-", width_mm=6.5, length_mm=16.0, material=PRESETS["thermal"],
                          layers=1, layer_height_mm=0.1).field
    bent = slice_quality(slice_field(field, SliceSettings()), field)
    unbent = slice_quality(slice_field(field, SliceSettings(bend_max_turn_deg=0.0)), field)
    assert bent["coverage"] > unbent["coverage"] + 0.015
    assert bent["overlap"] < unbent["overlap"] - 0.01
    assert bent["angle_error_deg"] < unbent["angle_error_deg"] + 1.0 + 0.2


@pytest.mark.parametrize("bad", [-1.0, 46.0, float("nan"), True, "1"])
def test_bend_budget_is_validated(bad):
    with pytest.raises(ValueError, match="bend_max_turn_deg"):
        SliceSettings(bend_max_turn_deg=bad)


def _arc_strip_normal_equations():
    """The arc strip's traced lines (the stiffest bench case) with their grid and the bend's normal
    matrices: spacing data (and its right-hand side) and turn."""
    field = D.arc_strip(length_mm=10.0, width_mm=2.0)
    grid = _grid(field)
    lines = _lines_the_bend_receives(field, grid)
    n = sum(len(l) for l in lines)
    data, rhs = bend._spacing_equations(lines, grid, spacing=SPACING, line_width=0.2).normal_equations(n)
    turn, _ = bend._turn_equations(lines, grid, SPACING)[0].normal_equations(n)
    return lines, grid, data, rhs, turn


@pytest.mark.parametrize("weight, tolerance", [(0.5, 1e-5), (0.1, 3e-5)])
def test_conjugate_gradients_match_a_direct_sparse_solve(monkeypatch, weight, tolerance):
    """The two-level preconditioned CG against scipy's direct solver on the same normal equations, for
    the arc strip's traced lines (the stiffest bench case), at the default starting weight and at the
    lowest (``BEND_WEIGHT_MIN_MM``). CG stops at a relative residual of 1e-5 (``BEND_RTOL``); the
    shifts' error is that times the system's conditioning, which the weaker turn term worsens: measured
    4.5e-6 and 1.2e-5 of the largest shift."""
    from scipy.sparse.linalg import spsolve

    assert bend.BEND_WEIGHT_MM == 0.5 and bend.BEND_WEIGHT_MIN_MM == 0.1
    lines, grid, data, rhs, turn = _arc_strip_normal_equations()
    direct = spsolve((data + weight ** 2 * turn).tocsc(), rhs)
    # a budget the starting weight meets: that weight alone, solved to BEND_RTOL
    monkeypatch.setattr(bend, "start_weight", lambda budget: weight)
    fitted = np.concatenate(bend_shifts(lines, grid, spacing=SPACING, line_width=0.2, max_mean_turn_deg=45.0))
    direct = np.clip(direct, -bend.BEND_MAX_SHIFT_RATIO * SPACING, bend.BEND_MAX_SHIFT_RATIO * SPACING)
    assert np.abs(fitted - direct).max() < tolerance * np.abs(direct).max() + 1e-9


def test_the_starting_weight_follows_the_budget():
    """``start_weight``: the default's 0.5 mm/rad at the default budget and below it (the search raises
    the weight from there), lower for larger budgets by the turn's law (mean added angle ~
    weight^-0.75: twice the budget, 2^(-1/0.75) the weight), never under the floor."""
    from icfprint.slicer.settings import BEND_MAX_MEAN_TURN_DEG

    assert bend.start_weight(BEND_MAX_MEAN_TURN_DEG) == pytest.approx(0.5)
    assert bend.start_weight(2 * BEND_MAX_MEAN_TURN_DEG) == pytest.approx(0.5 * 2 ** (-1 / 0.75))
    assert bend.start_weight(0.4) == bend.start_weight(0.01) == 0.5
    assert bend.start_weight(45.0) == bend.BEND_WEIGHT_MIN_MM


def test_line_level_preconditioner_solves_each_lines_tridiagonal_part():
    """The line level (LAPACK's tridiagonal LDL^T) against a direct sparse solve of the normal matrix's
    entries (i, i) and (i, i +- 1) within each line, built independently from its coordinates: to
    rounding (1e-9 of the largest component)."""
    from scipy.sparse.linalg import spsolve

    from icfprint.slicer.fill import line_owner

    lines, _, data, _, turn = _arc_strip_normal_equations()
    n = data.shape[0]
    owner = line_owner(lines)
    weight = 0.7
    coo = (data + weight ** 2 * turn).tocoo()
    keep = (owner[coo.row] == owner[coo.col]) & (np.abs(coo.row - coo.col) <= 1)
    tridiagonal = sparse.csc_matrix((coo.data[keep], (coo.row[keep], coo.col[keep])), shape=(n, n))
    r = np.random.default_rng(3).normal(size=n)
    expected = spsolve(tridiagonal, r)
    got = bend._TwoLevel(data, turn, owner).at(weight, two_level=False).matvec(r)
    assert np.abs(got - expected).max() < 1e-9 * np.abs(expected).max()


@pytest.mark.parametrize("make", [lambda: D.arc_strip(length_mm=20.0, width_mm=5.0),
                                  lambda: D.radial(shape=D.disk(radius_mm=5.0))], ids=["arc 20x5", "radial r5"])
@pytest.mark.parametrize("budget", [0.8, 45.0])  # the default, and the floor weight's largest shifts
def test_bent_paths_do_not_cross_themselves(make, budget):
    """Review of the seventh pass: 6-10 deg kinks with 0.4-11 um segments beside spliced joins flipped
    round when their vertices moved along normals several degrees apart (arc 20 x 5 mm: 3 paths, radial
    r 5: 2). Tiny segments are dropped before bending and a line whose segment would turn round stays
    unbent. Checked with shapely: every open path is simple."""
    from shapely.geometry import LineString

    field = make()
    tp = slice_field(field, SliceSettings(bend_max_turn_deg=budget))
    for p in range(tp.n_paths):
        xy = tp.path(p)[:, :2]
        assert np.array_equal(xy[0], xy[-1]) or LineString(xy).is_simple, p


@pytest.mark.parametrize("width, budget", [(0.5, 0.8), (1.0, 0.8), (1.0, None)])
def test_narrow_arc_strips_are_not_made_worse(width, budget):
    """Moving a curved line sideways in a splayed field turns it away from the director without turning
    it: the fit pays for the director's sideways rotation too. Without that, shifts drifted along a row of
    short lines (0.5 mm strip: 75.7 -> 71.8 % coverage, 4.5 -> 7.3 deg); measured at 0.8 deg 75.7 / 4.47
    (0.5 mm) and 91.4 / 23.5 / 2.42 (1 mm) against unbent 75.7 / 4.47 and 89.9 / 25.9 / 2.23. The default
    budget on the 1 mm strip (splay turn 5.7 deg) is capped at 2.7 deg: 92.7 / 19.8 / 3.51, its error at
    most the budget over the unbent lines' (uncapped it spent 4.5 deg for another 0.5 % coverage)."""
    field = D.arc_strip(length_mm=10.0, width_mm=width)
    bent = slice_quality(slice_field(field, SliceSettings(bend_max_turn_deg=budget)), field)
    unbent = slice_quality(slice_field(field, SliceSettings(bend_max_turn_deg=0.0)), field)
    assert bent["coverage"] > unbent["coverage"] - 0.005
    if budget is not None:
        assert bent["angle_error_deg"] < unbent["angle_error_deg"] + 0.5
    else:  # the cap holds the default to 3.51 deg; without it 4.53 (review)
        assert bent["angle_error_deg"] < 4.0


def test_splay_turn_of_radial_lines_has_its_closed_form():
    """On a radial field g = d psi / d n = 1 / r exactly (a step delta across a radius turns the director
    by delta / r), so straight radial lines from r0 to R ask each line to turn by spacing / 2 x the
    length-weighted mean of 1 / r: spacing ln(R / r0) / (2 (R - r0)). ``splay_turn`` with g from the grid
    (``sideways_rotation``, central differences over a quarter spacing) must give it to 1 %; the
    difference is the grid's bilinear interpolation of the doubled angle."""
    from icfprint.slicer.bend import _turn_equations, splay_turn

    field = D.radial(shape=D.disk(radius_mm=5.0))
    grid = _grid(field)
    r0, R = 1.0, 4.5
    radius = np.linspace(r0, R, 71)
    lines = [np.column_stack([radius * np.cos(a), radius * np.sin(a)]) for a in np.linspace(0, 2 * np.pi, 13)[:-1]]
    _, _, segment, (_, g) = _turn_equations(lines, grid, SPACING)
    expected = SPACING * math.log(R / r0) / (2 * (R - r0))
    assert splay_turn(g, segment, SPACING) == pytest.approx(expected, rel=0.01)
    # the defect core: capped at a quarter turn per segment, as the error floor is
    assert splay_turn(np.full(3, 1e6), np.ones(3), SPACING) == pytest.approx(0.25 * math.pi)
    assert splay_turn(np.zeros(0), np.zeros(0), SPACING) == 0.0


def test_the_default_budget_follows_the_splay_within_its_bounds():
    """``bend_budget``: a given budget is used as given; unset, 0.9 x the splay turn, never under the fixed
    default 0.8 deg nor over the cap where the weight search starts at its floor weight."""
    from icfprint.slicer.bend import BEND_SPLAY_SHARE, bend_budget
    from icfprint.slicer.settings import BEND_MAX_MEAN_TURN_DEG

    assert bend_budget(3.0, 0.5) == pytest.approx(math.radians(3.0))
    assert bend_budget(0.0, 0.5) == 0.0
    assert bend_budget(None, 0.0) == pytest.approx(math.radians(BEND_MAX_MEAN_TURN_DEG))
    assert bend_budget(None, math.radians(2.0)) == pytest.approx(BEND_SPLAY_SHARE * math.radians(2.0))
    assert bend_budget(None, 1.0) == pytest.approx(math.radians(bend_auto_max_deg()))
    assert bend_auto_max_deg() == pytest.approx(0.8 * 5 ** 0.75)
    assert bend.start_weight(bend_auto_max_deg()) == pytest.approx(bend.BEND_WEIGHT_MIN_MM)


@pytest.mark.parametrize("make, width", [
    # a 0.6 deg spiral: an open line near its centre was pulled inwards from 1.32 to 0.49 mm
    (lambda: D.DirectorField(regions=(D.DirectorRegion(
        polygon=D.rect(size_mm=(3.30606, 3.30606), corner_mm=(-1.65303, -1.65303)),
        angle=lambda x, y: np.arctan2(np.asarray(y) + 0.39958, np.asarray(x) + 0.26976) + 0.5 * np.pi
        + math.radians(0.6), label="spiral"),), name="spiral"), 0.34),
    # 0.352 mm lines (pi widths above min_path): a ring shrank from 1.72 to 1.09 mm, under pi widths
    (lambda: D.azimuthal(shape=D.disk(radius_mm=5.501), centre_mm=(0.7288, 0.9367)), 0.352)])
def test_the_bend_never_shortens_a_line_under_its_floor(make, width):
    """Fuzz round 9: what stretching could not give back, the bend took from lines' lengths. Every line
    at least min_path long before the bend stays so after it, and every ring keeps pi line widths."""
    import icfprint.slicer as slicer
    from icfprint.slicer.fill import polyline_length

    field = make()
    settings = SliceSettings(line_width_mm=width, spacing_mm=width, layers=1)
    grid = sample_field(field, cell_mm=width / 4, margin_mm=2 * width)  # as slice_field samples it
    captured = {}
    original = slicer.bend_lines  # slice_layer's own name for it

    def spy(lines, grid, **kw):
        captured["before"] = [l.copy() for l in lines]
        captured["after"] = original(lines, grid, **kw)
        return captured["after"]

    slicer.bend_lines = spy
    try:
        slice_layer(field, settings, grid=grid)
    finally:
        slicer.bend_lines = original
    for before, after in zip(captured["before"], captured["after"]):
        length = polyline_length(before)
        ring = len(before) > 2 and np.array_equal(before[0], before[-1])
        floor = min(length, max(1.0, np.pi * width if ring else 0.0))
        if length >= 1.0:
            assert polyline_length(after) >= floor - 1e-6


def _budgets_the_fit_used(field, settings):
    """The slice's Toolpaths and every ``bend_budget`` call as (max_mean_turn_deg, budget in deg), in
    order (a spy: no change to the slice)."""
    used = []
    original = bend.bend_budget

    def spy(max_mean_turn_deg, splay):
        out = original(max_mean_turn_deg, splay)
        used.append((max_mean_turn_deg, math.degrees(out)))
        return out

    bend.bend_budget = spy
    try:
        tp = slice_field(field, settings)
    finally:
        bend.bend_budget = original
    return tp, used


@pytest.mark.parametrize("bend_max_turn_deg", [None, 1.5])
def test_the_report_names_the_budget_the_fit_spent(bend_max_turn_deg):
    """``slice.bend_budget_deg`` (layer 0; the offset layer's in ``offset_layer``) is the budget the
    fit's weight search aimed at, whether it came from the field's splay (unset) or from the scene. Per
    layer the slicer resolves it once (from the splay if unset) and bend_shifts resolves the value it is
    handed. Unset, layer 0's is 0.9 x the splay turn of the lines the bend receives, recomputed from the
    exact field (radial disk: 2.22 deg, so 2.0), to 2 %: the grid's g is within 1 % of the exact one on
    radial lines (``test_splay_turn_of_radial_lines_has_its_closed_form``); set, it is the set value."""
    field = D.radial(shape=D.disk(radius_mm=5.0))
    tp, used = _budgets_the_fit_used(field, SliceSettings(layers=2, bend_max_turn_deg=bend_max_turn_deg))
    reported = [slice_quality(tp, field, layer=k)["bend_budget_deg"] for k in (0, 1)]
    aimed = [budget for handed, budget in used if handed is not None]  # bend_shifts' own calls
    assert aimed == pytest.approx(reported, rel=1e-12)  # the even layer, then the offset layer, in order
    assert len([handed for handed, _ in used if handed is None]) == (2 if bend_max_turn_deg is None else 0)
    layer0, layer1 = reported
    if bend_max_turn_deg is None:
        from icfprint.slicer.bend import BEND_SPLAY_SHARE

        lines = _lines_the_bend_receives(field, _grid(field))
        assert layer0 == pytest.approx(BEND_SPLAY_SHARE * _exact_splay_turn_deg(field, lines), rel=0.02)
    else:
        assert layer0 == layer1 == 1.5


@pytest.mark.parametrize("kw", [{"bend_max_turn_deg": 0.0}, {"variable_width": True}])
def test_no_budget_is_reported_where_nothing_was_bent(kw):
    field = D.radial(shape=D.disk(radius_mm=3.0))
    tp = slice_field(field, SliceSettings(**kw))
    assert tp.bend_budget_deg == (None,)
    assert "bend_budget_deg" not in slice_quality(tp, field)
