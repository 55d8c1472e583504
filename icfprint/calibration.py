"""Calibration prints (SI Fig S8): a grid of uniaxial line samples for a new ink batch.

Layout (bed frame, mm): priming durations are blocks side by side along x; inside a block, print
speeds are columns (x) and line spacings are rows (y). Each sample is a ``sample_mm = [sx, sy]``
rectangle filled with parallel lines along x (length sx) at its spacing, printed boustrophedon, each
line its own path so that every line start is primed with the sample's priming duration. Samples are
``gap_mm`` apart; priming blocks are ``2·gap_mm`` apart so the blocks read as groups. A purge line
runs under the whole grid, ``gap_mm`` below it, printed first at the profile's speed and priming.
The grid is centred on the bed, or its lower left corner (the purge line's start) put at the profile's
``origin_mm`` if that is set; if it does not fit (bed minus a 2 mm margin), a ValueError lists the
values whose samples would fall off.

Every sample's block in the G-code starts with ``; sample ID speed_mm_s=… spacing_mm=… priming_s=…``
and the CSV gives each sample's centre (x_mm, y_mm) on the bed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .gcode.fmt import format_number
from .gcode.plan import MovePlan, plan_moves
from .gcode.profiles import PROFILES, PrinterProfile
from .gcode.writer import gcode_summary, write_gcode
from .toolpaths import Toolpaths

DEFAULT_SPEEDS_MM_S = (2.0, 4.0, 6.0)
DEFAULT_SPACINGS_MM = (0.15, 0.2, 0.25)
DEFAULT_PRIMING_S = (0.5, 1.0)
BED_MARGIN_MM = 2.0


@dataclass(frozen=True, kw_only=True)
class CalibrationSample:
    sample_id: int  # 1-based, in print order
    speed_mm_s: float
    spacing_mm: float
    priming_s: float
    x_mm: float  # centre of the sample on the bed
    y_mm: float
    size_mm: tuple[float, float]
    lines: int


@dataclass(frozen=True, kw_only=True, eq=False)
class CalibrationJob:
    samples: tuple[CalibrationSample, ...]
    toolpaths: Toolpaths  # bed frame (origin_mm = (0, 0) in the plan)
    plan: MovePlan
    gcode: str
    csv: str
    summary: dict  # the report's gcode section (without "file")
    figure: object  # matplotlib.figure.Figure (plot.calibration.calibration_figure)
    bed_size_mm: tuple[float, float]
    purge_mm: tuple[tuple[float, float], tuple[float, float]]


def _values(name: str, values, default, *, positive: bool, distinct: bool = True) -> tuple[float, ...]:
    if values is None:
        return tuple(default)
    try:
        vals = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a list of numbers, got {values!r}") from None
    if not vals:
        raise ValueError(f"{name} must not be empty")
    for v in vals:
        if not math.isfinite(v) or (v <= 0 if positive else v < 0):
            raise ValueError(f"{name} values must be finite and {'> 0' if positive else '>= 0'}, got {v!r}")
    twice = sorted({v for v in vals if vals.count(v) > 1})
    if distinct and twice:  # a repeated speed, spacing or priming prints the same samples twice
        raise ValueError(f"{name} lists {', '.join(f'{v:g}' for v in twice)} more than once: each value is one "
                         "row or column of samples")
    return vals


def _layout(speeds, spacings, primings, sample, gap):
    """Lower-left corners of every sample relative to the grid's lower-left, plus the grid size."""
    sx, sy = sample
    block_w = len(speeds) * sx + (len(speeds) - 1) * gap
    width = len(primings) * block_w + (len(primings) - 1) * 2 * gap
    purge_h = gap  # purge line sits gap below the first row
    height = purge_h + len(spacings) * sy + (len(spacings) - 1) * gap
    corners = []
    for b, prime in enumerate(primings):
        for j, spacing in enumerate(spacings):
            for i, speed in enumerate(speeds):
                corners.append((speed, spacing, prime, b * (block_w + 2 * gap) + i * (sx + gap),
                                purge_h + j * (sy + gap)))
    return corners, width, height


def calibration_job(*, speeds_mm_s: Sequence[float] | None = None, spacings_mm: Sequence[float] | None = None,
                    priming_s: Sequence[float] | None = None, sample_mm: Sequence[float] = (10.0, 5.0),
                    gap_mm: float = 3.0, profile: PrinterProfile | str = "hyrel-30m", line_width_mm: float = 0.2,
                    layer_height_mm: float = 0.1, title: str = "calibration") -> CalibrationJob:
    """Plan, write and describe the calibration grid. Raises ValueError naming the bad field."""
    if isinstance(profile, str):
        if profile not in PROFILES:
            raise ValueError(f"profile = {profile!r} is not valid; choose one of: {', '.join(PROFILES)}")
        profile = PROFILES[profile]
    speeds = _values("speeds_mm_s", speeds_mm_s, DEFAULT_SPEEDS_MM_S, positive=True)
    spacings = _values("spacings_mm", spacings_mm, DEFAULT_SPACINGS_MM, positive=True)
    primings = _values("priming_s", priming_s, DEFAULT_PRIMING_S, positive=False)
    sample = _values("sample_mm", sample_mm, (10.0, 5.0), positive=True, distinct=False)  # (square is fine)
    if len(sample) != 2:
        raise ValueError(f"sample_mm must be [x, y], got {sample_mm!r}")
    if isinstance(gap_mm, bool) or not isinstance(gap_mm, (int, float)) or not math.isfinite(gap_mm) or gap_mm < 0:
        raise ValueError(f"gap_mm must be a finite number >= 0, got {gap_mm!r}")
    for key, value in (("line_width_mm", line_width_mm), ("layer_height_mm", layer_height_mm)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise ValueError(f"{key} must be a finite number > 0, got {value!r}")
    too_wide = [s for s in spacings if s > sample[1]]
    if too_wide:
        raise ValueError(f"spacings_mm {too_wide} exceed the sample height sample_mm[1] = {sample[1]:g} mm "
                         "(a sample needs at least two lines)")

    corners, width, height = _layout(speeds, spacings, primings, sample, float(gap_mm))
    bed = np.asarray(profile.bed_size_mm, dtype=float)
    usable = bed - 2 * BED_MARGIN_MM
    if width > usable[0] or height > usable[1]:
        raise ValueError(_misfit_message(corners, sample, width, height, usable, bed, primings, spacings))
    if profile.origin_mm is None:
        offset = (bed - np.array([width, height])) / 2.0
    else:  # the grid's lower left corner (the purge line's start), as a pattern's (0, 0) lands there
        # (fuzz round 13: an explicit printer.origin_mm was ignored and the grid centred anyway)
        offset = np.asarray(profile.origin_mm, dtype=float)
        if np.any(offset < 0) or np.any(offset + np.array([width, height]) > bed):
            raise ValueError(f"printer.origin_mm = [{offset[0]:g}, {offset[1]:g}] puts the {width:.1f} x {height:.1f} mm "
                             f"calibration grid off the {bed[0]:g} x {bed[1]:g} mm bed: choose an origin within "
                             f"[0, {bed[0] - width:.1f}] x [0, {bed[1] - height:.1f}] mm, or leave it unset (centred)")

    paths, speed_of_path, prime_of_path, comments, samples = [], [], [], {}, []
    # purge line first, gap below the grid, along its whole width
    purge_y = offset[1]
    purge = ((offset[0], purge_y), (offset[0] + width, purge_y))
    paths.append(np.array(purge))
    speed_of_path.append(profile.print_speed_mm_s)
    prime_of_path.append(profile.priming_s)
    comments[0] = "purge line"
    for sid, (speed, spacing, prime, cx, cy) in enumerate(corners, start=1):
        x0, y0 = offset[0] + cx, offset[1] + cy
        n_lines = int(math.floor(sample[1] / spacing + 1e-9)) + 1
        ys = y0 + np.arange(n_lines) * spacing
        ys += (sample[1] - (n_lines - 1) * spacing) / 2.0  # centre the lines in the sample height
        comments[len(paths)] = (f"sample {sid} speed_mm_s={format_number(speed, 6)} "
                                f"spacing_mm={format_number(spacing, 6)} priming_s={format_number(prime, 6)}")
        for k, y in enumerate(ys):
            xs = (x0, x0 + sample[0]) if k % 2 == 0 else (x0 + sample[0], x0)
            paths.append(np.array([[xs[0], y], [xs[1], y]]))
            speed_of_path.append(speed)
            prime_of_path.append(prime)
        samples.append(CalibrationSample(sample_id=sid, speed_mm_s=speed, spacing_mm=spacing, priming_s=prime,
                                         x_mm=float(x0 + sample[0] / 2), y_mm=float(y0 + sample[1] / 2),
                                         size_mm=(float(sample[0]), float(sample[1])), lines=n_lines))
    pts = np.vstack(paths)
    starts = np.concatenate([[0], np.cumsum([len(p) for p in paths])])
    n_paths = len(paths)
    toolpaths = Toolpaths(points=pts, starts=starts, layer=np.zeros(n_paths, dtype=int),
                          z_mm=np.full(n_paths, float(layer_height_mm)), width_mm=np.full(len(pts), float(line_width_mm)),
                          director_error_rad=np.zeros(len(pts) - n_paths), layer_height_mm=float(layer_height_mm))
    import dataclasses

    bed_profile = dataclasses.replace(profile, origin_mm=(0.0, 0.0))
    plan = plan_moves(toolpaths, bed_profile, line_width_mm=float(line_width_mm), layer_height_mm=float(layer_height_mm),
                      priming_s=np.array(prime_of_path), print_speed_mm_s=np.array(speed_of_path))
    params = {"calibration.speeds_mm_s": list(speeds), "calibration.spacings_mm": list(spacings),
              "calibration.priming_s": list(primings), "calibration.sample_mm": list(sample),
              "calibration.gap_mm": float(gap_mm), "slice.line_width_mm": float(line_width_mm),
              "layer_height_mm": float(layer_height_mm), "samples": len(samples)}
    # every printer key, as a scene's G-code lists them: `icfprint check` reads the limits from there
    # (the header's "origin on the bed" is the bed frame's, 0 0; printer.origin_mm the user's)
    from .scene import printer_table

    params.update({f"printer.{key}": value for key, value in printer_table(profile).items()})
    gcode = write_gcode(plan, bed_profile, params=params, title=title, path_comments=comments)
    csv = calibration_csv(samples)
    from .plot.calibration import calibration_figure

    figure = calibration_figure(samples, bed_size_mm=tuple(bed), purge_mm=purge)
    return CalibrationJob(samples=tuple(samples), toolpaths=toolpaths, plan=plan, gcode=gcode, csv=csv,
                          summary=gcode_summary(plan, text=gcode), figure=figure,
                          bed_size_mm=(float(bed[0]), float(bed[1])), purge_mm=purge)


def _list(values) -> str:
    return "[" + ", ".join(f"{v:g}" for v in sorted(values)) + "]"


def _misfit_message(corners, sample, width, height, usable, bed, primings, spacings) -> str:
    """Say which parameter values fall off the bed when the grid starts at the usable area's corner."""
    off: dict[float, tuple[set, set]] = {}
    for speed, spacing, prime, x, y in corners:
        if x + sample[0] > usable[0] + 1e-9 or y + sample[1] > usable[1] + 1e-9:
            speeds_off, spacings_off = off.setdefault(prime, (set(), set()))
            speeds_off.add(speed)
            spacings_off.add(spacing)
    parts = []
    for prime in primings:
        if prime in off:
            sp, spc = off[prime]
            parts.append(f"priming_s={prime:g}: speeds_mm_s {_list(sp)} x spacings_mm {_list(spc)}")
    n_off = sum(1 for c in corners if c[3] + sample[0] > usable[0] + 1e-9 or c[4] + sample[1] > usable[1] + 1e-9)
    return (f"calibration grid is {width:.1f} x {height:.1f} mm but the bed leaves {usable[0]:g} x {usable[1]:g} mm "
            f"(printer.bed_size_mm {bed[0]:g} x {bed[1]:g} minus {BED_MARGIN_MM:g} mm margins); {n_off} of "
            f"{len(corners)} samples do not fit: " + "; ".join(parts)
            + "; use fewer speeds_mm_s, spacings_mm or priming_s values, or a smaller sample_mm or gap_mm")


def calibration_csv(samples: Sequence[CalibrationSample]) -> str:
    """CSV text: sample_id, x_mm, y_mm (sample centre on the bed), speed_mm_s, spacing_mm, priming_s, lines."""
    rows = ["sample_id,x_mm,y_mm,speed_mm_s,spacing_mm,priming_s,lines"]
    for s in samples:
        rows.append(",".join([str(s.sample_id), format_number(s.x_mm, 3), format_number(s.y_mm, 3),
                              format_number(s.speed_mm_s, 6), format_number(s.spacing_mm, 6),
                              format_number(s.priming_s, 6), str(s.lines)]))
    return "\n".join(rows) + "\n"
