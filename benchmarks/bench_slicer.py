"""Slicer benchmark: quality and speed on the issue-6 patterns, the trade-off scan, and the speed targets.

Run:  python benchmarks/bench_slicer.py [--quick] [--scan] [--speed] [--outside] [--overshoot] [--round-ends]
      [--layers]
Prints markdown tables (paths, printed length, coverage, overlap, spill, error, shortest path, slice
and raster wall times). Times are compared with a baseline measured in the same run (slicing the 10 x 2 mm
arc strip), because the machine is shared and absolute times are noisy. Peak memory is the process's
max resident set size (ru_maxrss).
"""
from __future__ import annotations

import argparse
import resource
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from icfprint import director as D  # noqa: E402
from icfprint.folds import fold_template  # noqa: E402
from icfprint.materials import PRESETS  # noqa: E402
from icfprint.slicer import SliceSettings, layer_metrics, slice_field, slice_quality  # noqa: E402

VECTOR_SLICER = {
    "arc strip 10x2": "VS: cov 96.5 %, ovl 11.4 %, err 3.8 deg, 51 paths, shortest 0.4 mm, ~10 s",
    "radial disk r5": "VS: cov 97 %, ovl 11 %, 141 paths, shortest 0.09 mm",
}


def fold(kind: str, length: float = 16.0, width: float = 6.5):
    return fold_template(fold_type=kind, width_mm=width, length_mm=length, material=PRESETS["thermal"],
                         layers=1, layer_height_mm=0.1).field


UNBENT = SliceSettings(bend_max_turn_deg=0.0)  # constant width as traced (streamlines, contours, links)


def patterns(quick: bool):
    out = {
        "arc strip 10x2": lambda: D.arc_strip(length_mm=10.0, width_mm=2.0),
        "radial disk r5": lambda: D.radial(shape=D.disk(radius_mm=5.0)),
        "azimuthal disk r5": lambda: D.azimuthal(shape=D.disk(radius_mm=5.0)),
    }
    for kind in ("S+", "S-", "A+", "A-"):
        out[f"fold {kind} 6.5x16"] = (lambda k=kind: fold(k))
    if quick:
        out = {k: out[k] for k in list(out)[:3]}
    return out


def measure(field, settings):
    t0 = time.perf_counter()
    tp = slice_field(field, settings)
    t1 = time.perf_counter()
    q = slice_quality(tp, field, line_width_mm=settings.line_width_mm)  # the report's pixel
    t2 = time.perf_counter()
    return q, t1 - t0, t2 - t1


def row(name, q, t_slice, t_raster, baseline):
    return (f"| {name} | {q['paths']} | {q['printed_length_mm']:.0f} | {100 * q['coverage']:.1f} | "
            f"{100 * q['overlap']:.1f} | {100 * q['spill']:.2f} | {q['angle_error_deg']:.2f} | "
            f"{q['angle_error_floor_deg']:.2f} | "
            f"{q['min_path_mm']:.2f} | {q['travel_length_mm']:.0f} | {t_slice:.2f} | {t_slice / baseline:.1f} | "
            f"{t_raster:.2f} |")


HEADER = ("| pattern | paths | length mm | coverage % | overlap % | spill % | error deg | floor deg | shortest mm | "
          "travel mm | slice s | x baseline | raster s |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|")


def quality_tables(quick: bool, baseline: float):
    bent = "constant width (defaults: lines bent, mean turn <= 0.9 x the splay turn, 0.8-2.7 deg)"
    for label, settings in ((bent, SliceSettings()),
                            ("constant width, unbent streamlines (bend_max_turn_deg = 0)", UNBENT),
                            ("variable width", SliceSettings(variable_width=True))):
        print(f"\n### {label}\n\n{HEADER}")
        for name, make in patterns(quick).items():
            q, ts, tr = measure(make(), settings)
            print(row(name, q, ts, tr, baseline), flush=True)
            if settings.variable_width and name.startswith("radial"):
                # the radial field prints as a fan (slicer.fan); its streamlines for comparison
                q, ts, tr = measure(make(), replace(settings, radial_fan=False))
                print(row(f"{name}, streamlines (radial_fan = false)", q, ts, tr, baseline), flush=True)
    # [slice] serpentine: U-turns along the edges, against the default on a strip whose lines all cross it
    print(f"\n### constant width, serpentine = true (U-turns along the edges)\n\n{HEADER}")
    strip = D.uniform(shape=D.rect(size_mm=(10.0, 3.0)), angle_rad=np.pi / 2)
    q, ts, tr = measure(strip, SliceSettings())
    print(row("uniform strip 10x3 across, default", q, ts, tr, baseline), flush=True)
    serpentine = SliceSettings(serpentine=True)
    for name, make in {"uniform strip 10x3 across": lambda: strip, **patterns(quick)}.items():
        q, ts, tr = measure(make(), serpentine)
        print(row(name, q, ts, tr, baseline), flush=True)
    print("\nVector Slicer on the same patterns (issue 6):")
    for name, text in VECTOR_SLICER.items():
        print(f"- {name}: {text}")


def end_caps_table(quick: bool):
    """The same slices painted with flat path ends (the report's) and with round ones (Vector Slicer's fill
    matrix stamps a half disc on each end), for comparing with Vector Slicer's figures."""
    print("\n### path ends: flat (the report's) against round (Vector Slicer's fill matrix)\n")
    print("| pattern | width | flat: coverage / overlap / error | round: coverage / overlap / error |\n|---|---|---|---|")
    for label, settings in (("constant", SliceSettings()), ("variable", SliceSettings(variable_width=True))):
        for name, make in patterns(quick).items():
            field = make()
            tp = slice_field(field, settings)
            cells = []
            for round_ends in (False, True):
                m = layer_metrics(tp, field, layer=0, line_width_mm=settings.line_width_mm, round_ends=round_ends)
                cells.append(f"{100 * m['coverage']:.2f} / {100 * m['overlap']:.2f} / {m['angle_error_deg']:.2f}")
            print(f"| {name} | {label} | {cells[0]} | {cells[1]} |", flush=True)


def outside_patterns() -> dict:
    """Patterns outside the bench's seven, of the kinds issue 6's check slices ("patterns outside the
    examples"): other arc strips and fold sizes, uniform fields at small angles to an edge and on an
    L-shape, radial and azimuthal fields off their shape's centre and on its corner."""
    l_shape = D.polygon(points_mm=[(0, 0), (8, 0), (8, 3), (3, 3), (3, 7), (0, 7)])

    def uniform(shape, deg):
        return lambda: D.uniform(shape=shape, angle_rad=np.radians(deg))

    return {
        "arc strip 12x3": lambda: D.arc_strip(length_mm=12.0, width_mm=3.0),
        "arc strip 20x4": lambda: D.arc_strip(length_mm=20.0, width_mm=4.0),
        "uniform 7 deg, rectangle 10x3": uniform(D.rect(size_mm=(10.0, 3.0)), 7.0),
        "uniform 9 deg, rectangle 10x3": uniform(D.rect(size_mm=(10.0, 3.0)), 9.0),
        "uniform 3 deg, rectangle 20x5": uniform(D.rect(size_mm=(20.0, 5.0)), 3.0),
        "uniform 30 deg, L-shape 8x7": uniform(l_shape, 30.0),
        "radial, square 10x10, centre (0.3, -0.2)": lambda: D.radial(
            shape=D.rect(size_mm=(10.0, 10.0), corner_mm=(-5.0, -5.0)), centre_mm=(0.3, -0.2)),
        "azimuthal, disk r3, centre (0.4, 0.1)": lambda: D.azimuthal(shape=D.disk(radius_mm=3.0), centre_mm=(0.4, 0.1)),
        # a scene's rect has its corner at the origin, where the defect sits unless centre_mm moves it
        "radial, square 10x10 about its corner": lambda: D.radial(shape=D.rect(size_mm=(10.0, 10.0))),
        "fold S+ 5x12": lambda: fold("S+", length=12.0, width=5.0),
        "fold S- 4x10": lambda: fold("S-", length=10.0, width=4.0),
        "fold A- 5x12": lambda: fold("A-", length=12.0, width=5.0),
    }


# Issue 6's quality targets: coverage % at least, overlap % and mean director error (deg) at most
CONSTANT_WIDTH_TARGETS = (98.0, 6.0, 2.0)
VARIABLE_WIDTH_TARGETS = (99.5, 2.0, 1.0)


def targets_met(q, targets) -> str:
    """'+' or '-' for each of coverage, overlap and error of a ``slice_quality`` against ``targets``."""
    coverage, overlap, error = targets
    return "".join("+" if ok else "-" for ok in (100 * q["coverage"] >= coverage, 100 * q["overlap"] <= overlap,
                                                  q["angle_error_deg"] <= error))


def outside_table(baseline: float):
    """The outside patterns at both widths, with which of issue 6's targets each meets."""
    for label, settings, targets in (("constant width", SliceSettings(), CONSTANT_WIDTH_TARGETS),
                                     ("variable width", SliceSettings(variable_width=True), VARIABLE_WIDTH_TARGETS)):
        header = HEADER.replace(" raster s |", " raster s | met |") + "---|"
        print(f"\n### outside the bench, {label} (targets met: coverage, overlap, error)\n\n{header}")
        for name, make in outside_patterns().items():
            q, ts, tr = measure(make(), settings)
            print(f"{row(name, q, ts, tr, baseline)} {targets_met(q, targets)} |", flush=True)


def scan_cases() -> dict:
    """The patterns both trade-off scans run on."""
    return {"arc strip 10x2": D.arc_strip(length_mm=10.0, width_mm=2.0),
            "radial disk r5": D.radial(shape=D.disk(radius_mm=5.0)),
            "fold S+ 6.5x16": fold("S+")}


def scan(baseline: float):
    """The constant-width trade-off: termination ratio r (insertion r + 0.06) and the bend budget b."""
    print("\n### trade-off scan (constant width): termination ratio r (insertion r + 0.06), bend budget b\n")
    print("| pattern | r | b deg | coverage % | overlap % | error deg | paths | shortest mm |\n|---|---|---|---|---|---|---|---|")
    cases = scan_cases()
    for name, field in cases.items():
        for r in (0.6, 0.65, 0.7, 0.75, 0.8):
            for b in (0.0, 0.8, 1.6, 3.0):
                s = replace(SliceSettings(), termination_ratio=r, insert_ratio=r + 0.06, bend_max_turn_deg=b)
                q, _, _ = measure(field, s)
                print(f"| {name} | {r:.2f} | {b:.1f} | {100 * q['coverage']:.1f} | {100 * q['overlap']:.1f} | "
                      f"{q['angle_error_deg']:.2f} | {q['paths']} | {q['min_path_mm']:.2f} |", flush=True)


# Vector Slicer's figures from issue 6 (coverage %, overlap %, error deg; None: not given)
VECTOR_SLICER_POINTS = {"arc strip 10x2": (96.5, 11.4, 3.8), "radial disk r5": (97.0, 11.0, None)}


def beats(point, q) -> str:
    """'yes' if the slice is strictly better than Vector Slicer's point on every metric it gives."""
    cov, ovl, err = point
    better = (100 * q["coverage"] > cov and 100 * q["overlap"] < ovl
              and (err is None or q["angle_error_deg"] < err))
    return "yes" if better else "no"


def scan_seed_clearance(baseline: float):
    """Near Vector Slicer's points: the termination ratio r with the seed clearance (insertion ratio) i
    raised to 0.9, which on the arc strip gives points better than Vector Slicer's on all three metrics.
    The same settings on both patterns: no one setting here beats it on both (see the step table)."""
    print("\n### trade-off scan (constant width) near Vector Slicer's points: termination r, insertion i, bend b\n")
    print("| pattern | r | i | b deg | coverage % | overlap % | error deg | paths | better than Vector Slicer |\n"
          "|---|---|---|---|---|---|---|---|---|")
    cases = {name: field for name, field in scan_cases().items() if name in VECTOR_SLICER_POINTS}
    for name, field in cases.items():
        for r in (0.66, 0.7):
            for i in (r + 0.06, 0.9):
                for b in (2.2, 2.8):
                    s = replace(SliceSettings(), termination_ratio=r, insert_ratio=i, bend_max_turn_deg=b)
                    q, _, _ = measure(field, s)
                    print(f"| {name} | {r:.2f} | {i:.2f} | {b:.1f} | {100 * q['coverage']:.2f} | "
                          f"{100 * q['overlap']:.2f} | {q['angle_error_deg']:.2f} | {q['paths']} | "
                          f"{beats(VECTOR_SLICER_POINTS[name], q)} |", flush=True)


def scan_one_setting(baseline: float):
    """One setting better than Vector Slicer on both of its patterns: ends continued into gaps down to the
    termination ratio (gap_ratio = r), a larger bend budget, and r inside one step of the termination
    raster's staircase (see the next table). What it costs the fold templates' director error."""
    print("\n### one setting on both of Vector Slicer's patterns: r, i = r + 0.06, gap_ratio = r, b = 2.5 deg\n")
    print("| pattern | r | coverage % | overlap % | error deg | paths | better than Vector Slicer |\n"
          "|---|---|---|---|---|---|---|")
    cases = {**{name: field for name, field in scan_cases().items() if name in VECTOR_SLICER_POINTS},
             **{f"fold {kind} 6.5x16": fold(kind) for kind in ("S+", "S-", "A+", "A-")}}
    for name, field in cases.items():
        for r in (0.72, 0.725, 0.73, 0.735):
            s = replace(SliceSettings(), termination_ratio=r, insert_ratio=r + 0.06, gap_ratio=r, bend_max_turn_deg=2.5)
            q, _, _ = measure(field, s)
            point = VECTOR_SLICER_POINTS.get(name)
            print(f"| {name} | {r:.3f} | {100 * q['coverage']:.2f} | {100 * q['overlap']:.2f} | "
                  f"{q['angle_error_deg']:.2f} | {q['paths']} | {beats(point, q) if point else '-'} |", flush=True)


def scan_termination_steps(baseline: float):
    """Why the constant-width trade-off jumps between r = 0.67 and 0.68: the termination test reads a
    boolean raster (cells of spacing / 8) painted with integer-offset disks, so the distance at which a
    trace stops is a staircase in r. A diagnostic, not a setting: the raster's resolution is a module
    constant, set here for the run and restored (16 cells cost about four times the stamping)."""
    from icfprint.slicer import fill

    print("\n### termination steps: the same scan at raster cells of spacing / 8 (default) and / 16 "
          "(i = 0.9, b = 2.2 deg)\n")
    print("| pattern | cells per spacing | r | coverage % | overlap % | error deg |\n|---|---|---|---|---|---|")
    cases = {name: field for name, field in scan_cases().items() if name in VECTOR_SLICER_POINTS}
    default = fill.RASTER_CELLS_PER_SPACING
    try:
        for cells in (default, 16):
            fill.RASTER_CELLS_PER_SPACING = cells
            for name, field in cases.items():
                for r in (0.66, 0.67, 0.68, 0.69, 0.7):
                    s = replace(SliceSettings(), termination_ratio=r, insert_ratio=0.9, bend_max_turn_deg=2.2)
                    q, _, _ = measure(field, s)
                    print(f"| {name} | {cells} | {r:.2f} | {100 * q['coverage']:.2f} | {100 * q['overlap']:.2f} | "
                          f"{q['angle_error_deg']:.2f} |", flush=True)
    finally:
        fill.RASTER_CELLS_PER_SPACING = default


def scan_variable(baseline: float):
    """Variable width: the termination ratio (lines end later, neighbours widen into the gap)."""
    print("\n### trade-off scan (variable width): termination ratio r (insertion = r)\n")
    print("| pattern | r | coverage % | overlap % | error deg | paths | shortest mm |\n|---|---|---|---|---|---|---|")
    cases = scan_cases()
    for name, field in cases.items():
        for r in (0.5, 0.55, 0.62, 0.7):
            s = replace(SliceSettings(variable_width=True), termination_ratio=r, insert_ratio=r)
            q, _, _ = measure(field, s)
            print(f"| {name} | {r:.2f} | {100 * q['coverage']:.1f} | {100 * q['overlap']:.1f} | "
                  f"{q['angle_error_deg']:.2f} | {q['paths']} | {q['min_path_mm']:.2f} |", flush=True)


WIDTH_RANGE_LOW_ENDS = (0.6, 0.5, 0.4, 0.3)  # x line width; the high end stays at the default 1.4


def scan_width_range(baseline: float):
    """Variable width: how narrow a line may get. Where lines converge they print at the range's low end
    until one of them stops (0.05 under it, but never under 0.55: ``SliceSettings.termination``), and
    the bands held at it overlap their neighbours."""
    print("\n### variable width: the width range's low end (high end 1.4)\n")
    print("| pattern | low end | coverage % | overlap % | error deg | paths | shortest mm |\n|---|---|---|---|---|---|---|")
    for name, make in patterns(False).items():
        for low in WIDTH_RANGE_LOW_ENDS:
            s = SliceSettings(variable_width=True, width_range=(low, 1.4))
            q, _, _ = measure(make(), s)
            print(f"| {name} | {low:.1f} | {100 * q['coverage']:.2f} | {100 * q['overlap']:.2f} | "
                  f"{q['angle_error_deg']:.2f} | {q['paths']} | {q['min_path_mm']:.2f} |", flush=True)


def speed(baseline: float):
    """The issue's speed targets. The fold is sliced seven times and its median reported: single runs on
    the shared machine vary by 10-40 % (0.86-1.39 s in three runs of one version, 2026-12-14), more than
    the margin to the target (the 100 mm radial, 14-20 s a run, once)."""
    print("\n### speed targets\n")
    print("| case | target s | runs | slice s (median) | slice s (min-max) | x baseline | raster s | paths | "
          "coverage % | overlap % | error deg |\n|---|---|---|---|---|---|---|---|---|---|---|")
    cases = [("S+ fold 40 x 13 mm", lambda: fold("S+", length=40.0), 1.0, 7),
             ("radial 100 x 100 mm", lambda: D.radial(shape=D.rect(size_mm=(100.0, 100.0), corner_mm=(-50.0, -50.0))),
              20.0, 1)]
    for name, make, target, runs in cases:
        field = make()
        for label, settings in (("", SliceSettings()), (", unbent", UNBENT)):
            q, ts, tr = measure(field, settings)
            times = [ts] + [measure_slice(field, settings) for _ in range(runs - 1)]
            median = float(np.median(times))
            print(f"| {name}{label} | {target:.0f} | {runs} | {median:.2f} | {min(times):.2f}-{max(times):.2f} | "
                  f"{median / baseline:.1f} | {tr:.2f} | {q['paths']} | "
                  f"{100 * q['coverage']:.1f} | {100 * q['overlap']:.1f} | {q['angle_error_deg']:.2f} |", flush=True)
    # Variable width prints the radial pattern as a fan of rays (slicer.fan)
    field = cases[1][1]()
    q, ts, tr = measure(field, SliceSettings(variable_width=True))
    print(f"| radial 100 x 100 mm, variable width (the fan) | 20 | 1 | {ts:.2f} | {ts:.2f}-{ts:.2f} | "
          f"{ts / baseline:.1f} | {tr:.2f} | {q['paths']} | {100 * q['coverage']:.1f} | "
          f"{100 * q['overlap']:.1f} | {q['angle_error_deg']:.2f} |", flush=True)
    print(f"\npeak resident memory of this process: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0:.0f} MB "
          "(target <= 1024 MB)")


def measure_slice(field, settings) -> float:
    """Wall time of one slice (no quality raster)."""
    t0 = time.perf_counter()
    slice_field(field, settings)
    return time.perf_counter() - t0


OVERSHOOT_RATIOS = (0.0, 0.25, 0.5, 0.75, 1.0)


def overshoot_scan() -> None:
    """Coverage / overlap / spill as oblique path ends are moved further past the edge (``end_overshoot``,
    0 = on the edge; ``slicer.ends``), at both widths, on patterns whose lines meet edges obliquely."""
    outside = outside_patterns()
    cases = {"uniform 30 deg, L-shape 8x7": outside["uniform 30 deg, L-shape 8x7"],
             "radial, square 10x10, centre (0.3, -0.2)": outside["radial, square 10x10, centre (0.3, -0.2)"],
             "fold S- 6.5x16": lambda: fold("S-"), "fold S+ 5x12": outside["fold S+ 5x12"],
             "arc strip 10x2": lambda: D.arc_strip(length_mm=10.0, width_mm=2.0)}
    head = " | ".join(f"f = {f:g}" for f in OVERSHOOT_RATIOS)
    print(f"\n### oblique ends past the edge: end_overshoot f (coverage % / overlap % / spill %)\n\n"
          f"| pattern | width | {head} |\n|---|---|" + "---|" * len(OVERSHOOT_RATIOS))
    for name, make in cases.items():
        field = make()
        for variable in (False, True):
            cells = []
            for f in OVERSHOOT_RATIOS:
                s = SliceSettings(variable_width=variable, end_overshoot=f)
                q = slice_quality(slice_field(field, s), field, line_width_mm=s.line_width_mm)
                cells.append(f"{100 * q['coverage']:.2f} / {100 * q['overlap']:.2f} / {100 * q['spill']:.2f}")
            print(f"| {name} | {'variable' if variable else 'constant'} | " + " | ".join(cells) + " |")


def layers_table(quick: bool) -> None:
    """Layer 0 against the odd layer (``alternate_offset``: re-sliced half a spacing over) of 2-layer
    slices, at both widths, on the bench and outside-bench patterns: the folds' example scenes print 4
    layers, the disks' 2, so half of a print is odd layers."""
    from icfprint.stages import stacked_share

    print("\n### layer 0 against the odd layer (2 layers, alternate_offset): paths, coverage % / overlap % / "
          "error deg, and the odd layer's vertices within a quarter spacing of layer 0's lines\n\n"
          "| pattern | width | layer 0 | odd layer | stacked share |\n|---|---|---|---|---|")
    cases = dict(patterns(quick))
    if not quick:
        cases.update(outside_patterns())
    for name, make in cases.items():
        field = make()
        for variable in (False, True):
            settings = SliceSettings(variable_width=variable, layers=2)
            tp = slice_field(field, settings)
            cells = []
            for layer in (0, 1):
                m = layer_metrics(tp, field, layer=layer, line_width_mm=settings.line_width_mm)
                cells.append(f"{int((tp.layer == layer).sum())}, {100 * m['coverage']:.2f} / "
                             f"{100 * m['overlap']:.2f} / {m['angle_error_deg']:.2f}")
            stacked = stacked_share(tp, 0, 1, spacing_mm=settings.spacing_mm)
            print(f"| {name} | {'variable' if variable else 'constant'} | {cells[0]} | {cells[1]} | "
                  f"{stacked:.2f} |", flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="three patterns only")
    parser.add_argument("--scan", action="store_true", help="also the constant- and variable-width trade-off scans")
    parser.add_argument("--speed", action="store_true", help="also the 40 x 13 mm fold and 100 x 100 mm radial")
    parser.add_argument("--outside", action="store_true",
                        help="also patterns outside the bench's seven, with the targets each meets")
    parser.add_argument("--overshoot", action="store_true",
                        help="also the scan of end_overshoot (oblique path ends printed past the edge)")
    parser.add_argument("--layers", action="store_true",
                        help="also layer 0 against the odd (offset) layer of 2-layer slices")
    parser.add_argument("--round-ends", action="store_true",
                        help="also the patterns painted with round path ends, as Vector Slicer paints them")
    args = parser.parse_args(argv)
    field = D.arc_strip(length_mm=10.0, width_mm=2.0)
    # The first slice in a process loads the compiled kernels (slicer.kernels, about 0.2 s; about 13 s once
    # after an install, when numba compiles them): timed apart, so that every row is a warm slice.
    first = measure_slice(field, SliceSettings())
    baseline = measure_slice(field, SliceSettings())
    print(f"baseline: slicing the 10 x 2 mm arc strip took {baseline:.3f} s (shared 2-core machine); "
          f"the process's first slice, loading the compiled kernels, {first:.3f} s")
    quality_tables(args.quick, baseline)
    if args.scan:
        scan(baseline)
        scan_seed_clearance(baseline)
        scan_one_setting(baseline)
        scan_termination_steps(baseline)
        scan_variable(baseline)
        scan_width_range(baseline)
    if args.outside:
        outside_table(baseline)
    if args.overshoot:
        overshoot_scan()
    if args.round_ends:
        end_caps_table(args.quick)
    if args.layers:
        layers_table(args.quick)
    if args.speed:
        speed(baseline)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
