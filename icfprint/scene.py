"""Scene files: a strict TOML loader into frozen, keyword-only configuration records.

Every table of the scene (DESIGN.md, "Scene file") has one frozen dataclass here. The loader rejects
unknown keys (listing the valid ones), wrong types and out-of-range values with a ``SceneError`` whose
message names the key as ``table.key``; nothing is coerced silently except an integer where a float is
expected. ``dump_scene`` writes the fully resolved scene back as TOML that loads to the same scene.

Field metadata drives validation: ``choices`` (allowed strings), ``min``/``max`` (inclusive bounds),
``gt`` (exclusive lower bound), ``doc``. Lengths are mm, angles degrees, speeds mm/s, times s.
"""
from __future__ import annotations

import dataclasses
import math
import re
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .gcode.profiles import PROFILES, PrinterProfile
from .materials import PRESETS, Material, incompressible_thickness


class SceneError(ValueError):
    """A scene (or command-line value) that cannot be used; the message names the key."""


FOLD_TYPES = ("S+", "S-", "A+", "A-")
PATTERN_KINDS = ("radial", "azimuthal", "uniform", "arc_strip", "grid")
SHAPE_KINDS = ("disk", "rect", "polygon")
HINGES = ("free", "sprung", "metric", "shell", "auto")
FLANKS = ("wunderlich", "narrow")
RIDGE_MODELS = ("none", "analytic", "thin", "fe", "auto")
OUTPUTS = ("prediction", "ridge", "mesh", "preview", "paths", "gcode")
PATHS_COLOURS = ("error", "angle")  # NAME_paths.png: segments coloured by director error or printed direction
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}$")


def _f(default, **meta):
    return field(default=default, metadata=meta)


@dataclass(frozen=True, kw_only=True)
class ShapeConfig:
    kind: str = _f("rect", choices=SHAPE_KINDS)
    radius_mm: float | None = _f(None, gt=0, max=1000)
    size_mm: tuple[float, float] | None = _f(None, gt=0, max=1000)
    points_mm: tuple[tuple[float, float], ...] | None = _f(None, min=-1000, max=1000)
    holes_mm: tuple[tuple[tuple[float, float], ...], ...] = _f((), allow_empty=True, min=-1000, max=1000)


@dataclass(frozen=True, kw_only=True)
class FoldConfig:
    type: str = _f("S+", choices=FOLD_TYPES)
    width_mm: float = _f(6.5, gt=0, max=500)
    straight_width_mm: float | None = _f(None, gt=0, max=500, doc="A± only; default width_mm")
    length_mm: float = _f(16.0, gt=0, max=500)
    layers: int = _f(4, min=1, max=1000)
    layer_height_mm: float = _f(0.1, gt=0, max=10)


@dataclass(frozen=True, kw_only=True)
class PatternConfig:
    kind: str = _f("arc_strip", choices=PATTERN_KINDS)
    angle_deg: float = _f(0.0, min=-360, max=360, doc="uniform only")
    centre_mm: tuple[float, float] = _f((0.0, 0.0), min=-1000, max=1000,
                                        doc="radial and azimuthal only: the defect's position")
    shape: ShapeConfig | None = _f(None)
    file: str | None = _f(None, doc="grid only: .npz file or Vector Slicer pattern folder")
    layers: int = _f(1, min=1, max=1000)
    layer_height_mm: float = _f(0.1, gt=0, max=10)


@dataclass(frozen=True, kw_only=True)
class RidgeConfig:
    radius_mm: float = _f(1.0, gt=0, max=1e4)
    thickness_mm: float = _f(0.01, gt=0, max=1e3)
    alpha_deg: tuple[float, float] = _f((54.0, 72.0), gt=0, max=180)


@dataclass(frozen=True, kw_only=True)
class PredictConfig:
    hinge: str = _f("metric", choices=HINGES)
    hinge_angle_deg: float = _f(90.0, min=0, max=360, doc="sprung only: preferred opening angle")
    hinge_stiffness: float = _f(0.01, min=0, max=1e9, doc="sprung only: mm^2/rad^2 per unit shear modulus")
    flank: str = _f("wunderlich", choices=FLANKS)
    ridge: str = _f("none", choices=RIDGE_MODELS)
    tolerance: float = _f(1e-4, min=1e-7, max=0.1, doc="finer than 1e-7 is below the models' round-off")
    model_tolerance: float = _f(0.02, gt=0, max=1)


@dataclass(frozen=True, kw_only=True)
class SliceConfig:
    line_width_mm: float = _f(0.2, gt=0, max=10)
    spacing_mm: float = _f(0.2, gt=0, max=10)
    min_path_mm: float = _f(1.0, min=0, max=1000)
    variable_width: bool = _f(False)
    width_range: tuple[float, float] = _f((0.6, 1.4), gt=0, max=10)
    alternate_offset: bool = _f(True)
    serpentine: bool = _f(False, doc="join neighbouring lines that end on one edge by a U-turn along it: fewer "
                                     "starts and stops, but the turns run across the director")
    radial_fan: bool = _f(True, doc="variable width on a radial pattern: straight rays from its centre whose "
                                    "number doubles at fixed radii, so every ray narrows on both sides at once")
    bend_max_turn_deg: float | None = _f(None, min=0, max=45,
                                         doc="constant width: mean turn away from the director spent on even "
                                             "spacing; default 0.9 x the turn the field's splay asks for, "
                                             "within 0.8-2.7; 0 = unbent")
    termination_ratio: float | None = _f(None, min=0.3, max=1.0,
                                         doc="x spacing: a line ends this close to another; default 0.7 "
                                             "(variable width: 0.05 under the width range's low end, 0.55-0.75)")
    insert_ratio: float | None = _f(None, min=0.3, max=1.0,
                                    doc="x spacing: a new line starts in a gap this wide on both sides; default "
                                        "the termination ratio")
    splay_insert_ratio: float | None = _f(None, min=0.3, max=1.0,
                                          doc="x spacing: where the field splays, a new line starts in a gap this "
                                              "wide on both sides instead, if wider; default 0.80 (variable "
                                              "width: the insertion ratio)")
    gap_ratio: float | None = _f(None, min=0.3, max=1.0,
                                 doc="x spacing: a line end stopped beside one neighbour goes on while the gap it "
                                     "leaves is wider than 2 x this; default the larger of 0.73 and the termination "
                                     "ratio (variable width: the termination ratio)")
    edge_max_error_deg: float | None = _f(None, min=0, max=90,
                                          doc="a contour line runs along an edge or seam where the director is "
                                              "within this angle of it; default 15, 0 = no contours")
    end_overshoot: float | None = _f(None, min=0, max=1,
                                     doc="a path end meeting an edge at an angle is printed past it by this "
                                         "fraction of the triangle its flat end leaves unprinted; default 0.5, "
                                         "0 = ends on the edge, 1 = no hole")


@dataclass(frozen=True, kw_only=True)
class CalibrationConfig:
    speeds_mm_s: tuple[float, ...] = _f((2.0, 4.0, 6.0), min=0.01, max=1000)
    spacings_mm: tuple[float, ...] = _f((0.15, 0.2, 0.25), min=0.01, max=100)
    priming_s: tuple[float, ...] = _f((0.5, 1.0), min=0, max=600)
    sample_mm: tuple[float, float] = _f((10.0, 5.0), gt=0, max=1000)
    gap_mm: float = _f(3.0, min=0, max=1000)


@dataclass(frozen=True, kw_only=True)
class OutputsConfig:
    want: tuple[str, ...] = _f(("gcode", "paths", "prediction", "preview", "mesh"), choices=OUTPUTS)
    paths_layer: int = _f(0, min=0, max=999, doc="the layer NAME_paths.png draws (0 = the first)")
    paths_colour: str = _f("error", choices=PATHS_COLOURS,
                           doc="NAME_paths.png colours segments by director error or printed direction")


@dataclass(frozen=True, kw_only=True)
class Scene:
    name: str
    material: Material
    fold: FoldConfig | None = None
    pattern: PatternConfig | None = None
    ridge: RidgeConfig | None = None
    predict: PredictConfig = PredictConfig()
    slice: SliceConfig = SliceConfig()
    printer: PrinterProfile = PROFILES["hyrel-30m"]
    calibration: CalibrationConfig = CalibrationConfig()
    outputs: OutputsConfig = OutputsConfig()
    base_dir: Path = Path(".")  # the scene file's folder; relative paths resolve from here (not dumped)
    # [calibration] given and no [fold], [pattern] or [ridge]: a calibration print's scene, which the
    # scene commands refuse (not compared; the dump leaves its implied default [fold] out, so it loads
    # back calibration-only)
    calibration_only: bool = field(default=False, compare=False)
    # the [printer] keys the scene file set (besides profile): what `calibrate --printer P` keeps on P's
    # stock profile (not compared: a dumped scene sets them all)
    printer_keys: tuple[str, ...] = field(default=(), compare=False)
    # the [fold], [pattern] or [ridge] table the scene file gave (none: the default fold is filled in)
    source_tables: tuple[str, ...] = field(default=(), compare=False)

    @property
    def layers(self) -> int:
        source = self.fold or self.pattern
        return source.layers if source else 1

    @property
    def layer_height_mm(self) -> float:
        source = self.fold or self.pattern
        return source.layer_height_mm if source else 0.1

    @property
    def layer_height_key(self) -> str:
        """The scene key that sets ``layer_height_mm`` (for messages)."""
        return "fold.layer_height_mm" if self.fold is not None else "pattern.layer_height_mm"


# Printer fields: physical ranges of a desktop direct-ink-writing printer. Lower bounds keep feeds
# printable at the writer's precision (F to 0.1 mm/min: 0.01 mm/s is F0.6); upper bounds keep every number
# far inside what the writer formats (and what any real machine does).
_PRINTER_BOUNDS: dict[str, dict] = {
    "bed_size_mm": {"gt": 0, "max": 2000}, "max_z_mm": {"gt": 0, "max": 2000},
    "origin_mm": {"min": -10000, "max": 10000}, "tool_offset_mm": {"min": -1000, "max": 1000},
    "first_layer_height_mm": {"gt": 0, "max": 10},
    "print_speed_mm_s": {"min": 0.01, "max": 1000}, "travel_speed_mm_s": {"min": 0.01, "max": 1000},
    "z_speed_mm_s": {"min": 0.01, "max": 1000},
    "nozzle_temp_c": {"min": 0, "max": 300}, "bed_temp_c": {"min": 0, "max": 150},
    "min_extrude_temp_c": {"min": 0, "max": 300},
    "priming_s": {"min": 0, "max": 600}, "unpriming_s": {"min": 0, "max": 600},
    "z_hop_mm": {"min": 0, "max": 100}, "z_hop_min_travel_mm": {"min": 0, "max": 10000},
    "tool": {"min": 0, "max": 99}, "flow_multiplier": {"gt": 0, "max": 100},
    "pulses_per_ul": {"gt": 0, "max": 1e7}, "priming_rate_pulses_s": {"gt": 0, "max": 1e7},
    "syringe_diameter_mm": {"gt": 0, "max": 100}, "retract_mm": {"min": 0, "max": 100},
    "nozzle_diameter_mm": {"gt": 0, "max": 10}, "max_extrude_only_mm": {"gt": 0, "max": 1000},
}


# ----------------------------------------------------------------------------------------------
# generic strict builder
def _type_name(tp) -> str:
    origin = typing.get_origin(tp)
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            inner = _type_name(args[0]).removeprefix("an ").removeprefix("a ")
            return "a list of lists" if inner.startswith("list") else f"a list of {inner}s"
        return f"a list of {len(args)} values"
    return str(tp)


def _shown(value) -> str:
    """A value for an error message: TOML integers have no size limit, so a long one is cut short."""
    try:
        text = repr(value)
    except ValueError:  # an int beyond Python's 4300-digit str() limit (only through the Python API)
        return f"an integer of {value.bit_length()} bits"
    return text if len(text) <= 40 else f"{text[:20]}... ({len(text)} characters)"


def _check_number(value, key: str, meta: dict, integer: bool) -> float | int:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(f"{key} must be {'an integer' if integer else 'a number'}, got {_shown(value)}")
    if integer and not isinstance(value, int):
        raise SceneError(f"{key} must be an integer, got {_shown(value)}")
    lo, hi, gt = meta.get("min"), meta.get("max"), meta.get("gt")
    try:
        finite = math.isfinite(value)
    except OverflowError:  # an integer beyond the float range (int too large to convert to float)
        finite = False
    if not finite:
        bounds = [f">= {lo}" if lo is not None else "", f"> {gt}" if gt is not None else "",
                  f"<= {hi}" if hi is not None else ""]
        within = " and ".join(b for b in bounds if b)
        raise SceneError(f"{key} must be a finite number{' ' + within if within else ''}, got {_shown(value)}")
    if gt is not None and not value > gt:
        raise SceneError(f"{key} must be > {gt}, got {_shown(value)}")
    if lo is not None and value < lo:
        raise SceneError(f"{key} must be >= {lo}, got {_shown(value)}")
    if hi is not None and value > hi:
        raise SceneError(f"{key} must be <= {hi}, got {_shown(value)}")
    return value if integer else float(value)


def _convert(value, tp, key: str, meta: dict):
    """Check one TOML value against a type hint (and metadata bounds); return the typed value."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        return _convert(value, inner[0], key, meta)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise SceneError(f"{key} must be a table, got {value!r}")
        return _build(tp, value, key)
    if tp is bool:
        if not isinstance(value, bool):
            raise SceneError(f"{key} must be true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise SceneError(f"{key} must be a string, got {value!r}")
        choices = meta.get("choices")
        if choices is not None and value not in choices:
            raise SceneError(f"{key} = {value!r} is not valid; choose one of: {', '.join(choices)}")
        return value
    if tp in (int, float):
        return _check_number(value, key, meta, tp is int)
    if origin is tuple:
        if not isinstance(value, list):
            raise SceneError(f"{key} must be {_type_name(tp)}, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            if not value and not meta.get("allow_empty"):
                raise SceneError(f"{key} must not be empty")
            if len(value) > 10000:
                raise SceneError(f"{key} has {len(value)} entries; at most 10000 are allowed")
            inner_meta = {k: v for k, v in meta.items() if k != "allow_empty"}
            return tuple(_convert(v, args[0], f"{key}[{i}]", inner_meta) for i, v in enumerate(value))
        if len(value) != len(args):
            raise SceneError(f"{key} must be {_type_name(tp)}, got {len(value)}: {value!r}")
        return tuple(_convert(v, a, f"{key}[{i}]", meta) for i, (v, a) in enumerate(zip(value, args)))
    raise TypeError(f"scene loader cannot handle type {tp!r} of {key}")  # a programming error


def _build(cls, table: dict, where: str, extra: dict | None = None):
    """Build dataclass ``cls`` from a TOML table, rejecting unknown keys and bad values."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init and f.name != "base_dir"}
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise SceneError(f"unknown key {where + '.' if where else ''}{unknown[0]}; valid keys of "
                         f"[{where or 'scene'}]: {', '.join(sorted(fields))}")
    kwargs = dict(extra or {})
    for name, value in table.items():
        key = f"{where}.{name}" if where else name
        kwargs[name] = _convert(value, hints[name], key, dict(fields[name].metadata))
    try:
        return cls(**kwargs)
    except SceneError:
        raise
    except (ValueError, TypeError) as exc:
        raise SceneError(f"[{where}]: {exc}") from None


# ----------------------------------------------------------------------------------------------
# tables with extra rules
def _material(table: dict) -> Material:
    valid = ("preset", "lambda_par", "lambda_perp", "lambda_thick")
    unknown = sorted(set(table) - set(valid))
    if unknown:
        raise SceneError(f"unknown key material.{unknown[0]}; valid keys of [material]: {', '.join(valid)}")
    preset = table.get("preset")
    if preset is None and "lambda_par" not in table and "lambda_perp" not in table:
        preset = "thermal"  # the default preset, which lambda_thick may override (review: it was refused)
    if preset is not None:
        if not isinstance(preset, str) or preset not in PRESETS:
            raise SceneError(f"material.preset = {preset!r} is not valid; choose one of: "
                             f"{', '.join(PRESETS)} (or give lambda_par and lambda_perp)")
        base = PRESETS[preset]
        if "lambda_par" in table or "lambda_perp" in table:
            raise SceneError("material: give either preset or lambda_par/lambda_perp, not both "
                             "(lambda_thick may override a preset)")
        thick = table.get("lambda_thick", base.lambda_thick)
        thick = _check_number(thick, "material.lambda_thick", {"gt": 0, "max": 100}, False)
        return Material(lambda_par=base.lambda_par, lambda_perp=base.lambda_perp, lambda_thick=thick,
                        preset=preset)
    missing = [k for k in ("lambda_par", "lambda_perp") if k not in table]
    if missing:
        raise SceneError(f"material.{missing[0]} is missing; give preset = "
                         f"{' | '.join(repr(p) for p in PRESETS)} or both lambda_par and lambda_perp")
    ll = _check_number(table["lambda_par"], "material.lambda_par", {"gt": 0, "max": 100}, False)
    lp = _check_number(table["lambda_perp"], "material.lambda_perp", {"gt": 0, "max": 100}, False)
    if "lambda_thick" in table:
        lt = _check_number(table["lambda_thick"], "material.lambda_thick", {"gt": 0, "max": 100}, False)
    else:
        # derived: a message naming lambda_thick alone pointed at a key the scene does not have (audit)
        lt = incompressible_thickness(ll, lp)
        if not lt <= 100:
            raise SceneError(f"material.lambda_par and material.lambda_perp: the thickness stretch they imply, "
                             f"lambda_thick = 1/(lambda_par*lambda_perp) = {lt:.4g}, must be <= 100 (larger "
                             "stretches, or give material.lambda_thick)")
    return Material(lambda_par=ll, lambda_perp=lp, lambda_thick=lt, preset=None)


def _printer(table: dict) -> PrinterProfile:
    profile = table.get("profile", "hyrel-30m")
    if not isinstance(profile, str) or profile not in PROFILES:
        raise SceneError(f"printer.profile = {profile!r} is not valid; choose one of: {', '.join(PROFILES)}")
    base = PROFILES[profile]
    hints = typing.get_type_hints(PrinterProfile)
    settable = sorted(f.name for f in dataclasses.fields(PrinterProfile) if f.name not in ("name", "dialect"))
    overrides = {}
    for name, value in table.items():
        if name == "profile":
            continue
        if name not in settable:
            raise SceneError(f"unknown key printer.{name}; valid keys of [printer]: profile, {', '.join(settable)}")
        meta = _PRINTER_BOUNDS.get(name, {})  # only booleans (uv) have none: tests/test_scene.py
        overrides[name] = _convert(value, hints[name], f"printer.{name}", meta)
    try:
        return dataclasses.replace(base, **overrides)
    except (ValueError, TypeError) as exc:
        raise SceneError(f"[printer]: {exc}") from None


def _pattern(table: dict, base_dir: Path) -> PatternConfig:
    pattern = _build(PatternConfig, table, "pattern")
    if pattern.kind == "grid":
        if pattern.file is None:
            raise SceneError("pattern.file is required for kind = 'grid' (.npz file or Vector Slicer folder)")
        path = Path(pattern.file)
        if not path.is_absolute():
            path = base_dir / path
        if not path.exists():
            raise SceneError(f"pattern.file: {path} does not exist")
        pattern = dataclasses.replace(pattern, file=str(path.resolve()))
    elif pattern.file is not None:
        raise SceneError(f"pattern.file is only used with kind = 'grid', not {pattern.kind!r}")
    # keys the kind never reads are refused like pattern.file, not ignored (CLI fuzz): a grid's shape is
    # its mask; only a uniform field has an angle (0, the default, is what a dumped scene writes for all)
    if pattern.kind == "grid" and pattern.shape is not None:
        raise SceneError("pattern.shape is not used with kind = 'grid': the grid's mask is its shape")
    if pattern.kind != "uniform" and pattern.angle_deg != 0.0:
        raise SceneError(f"pattern.angle_deg is only used with kind = 'uniform', not {pattern.kind!r}")
    if pattern.kind not in ("radial", "azimuthal") and tuple(pattern.centre_mm) != (0.0, 0.0):
        raise SceneError(f"pattern.centre_mm is only used with kind = 'radial' or 'azimuthal', not {pattern.kind!r}")
    if pattern.kind in ("radial", "azimuthal", "uniform", "arc_strip") and pattern.shape is None:
        default = {"radial": ShapeConfig(kind="disk", radius_mm=5.0),
                   "azimuthal": ShapeConfig(kind="disk", radius_mm=5.0),
                   "uniform": ShapeConfig(kind="rect", size_mm=(10.0, 2.0)),
                   "arc_strip": ShapeConfig(kind="rect", size_mm=(10.0, 2.0))}[pattern.kind]
        pattern = dataclasses.replace(pattern, shape=default)
    if pattern.kind == "arc_strip" and pattern.shape.kind != "rect":
        raise SceneError("pattern.shape.kind must be 'rect' for kind = 'arc_strip' (the strip is (0,0)-(L,w))")
    if pattern.shape is not None:
        _check_shape(pattern.shape)
    return pattern


_SHAPE_KEYS = {"disk": ("radius_mm",), "rect": ("size_mm",), "polygon": ("points_mm", "holes_mm")}


def _check_shape(shape: ShapeConfig) -> None:
    needed = _SHAPE_KEYS[shape.kind][0]
    if getattr(shape, needed) is None:
        raise SceneError(f"pattern.shape.{needed} is required for shape kind = {shape.kind!r}")
    for key in ("radius_mm", "size_mm", "points_mm", "holes_mm"):
        if key not in _SHAPE_KEYS[shape.kind] and getattr(shape, key) not in (None, ()):
            raise SceneError(f"pattern.shape.{key} is not used by shape kind = {shape.kind!r} "
                             f"(it takes {', '.join(_SHAPE_KEYS[shape.kind])})")
    if shape.kind == "polygon" and len(shape.points_mm) < 3:
        raise SceneError("pattern.shape.points_mm needs at least 3 points")
    for i, ring in enumerate(shape.holes_mm):
        if len(ring) < 3:
            raise SceneError(f"pattern.shape.holes_mm[{i}] needs at least 3 points")
    if shape.kind == "polygon":
        import shapely
        from shapely.geometry import Polygon

        outline = Polygon(shape.points_mm)
        if not outline.is_valid or outline.area <= 0:
            raise SceneError(f"pattern.shape.points_mm is not a simple polygon of positive area "
                             f"({shapely.is_valid_reason(outline)}, area {outline.area:.3g} mm^2)")
        for i, ring in enumerate(shape.holes_mm):
            hole = Polygon(ring)
            # contains() also takes a hole along the outline's edge, which the geometry stage then refused
            # as a self-intersecting polygon (review): the polygon with the hole must be valid too
            if (not hole.is_valid or hole.area <= 0 or not outline.contains(hole)
                    or not Polygon(shape.points_mm, [ring]).is_valid):
                raise SceneError(f"pattern.shape.holes_mm[{i}] must be a simple polygon of positive area "
                                 "inside points_mm (touching its outline at most at points)")


TOP_KEYS = ("name", "material", "fold", "pattern", "ridge", "predict", "slice", "printer",
            "calibration", "outputs")


def scene_from_dict(data: dict, *, base_dir: Path = Path("."), default_name: str = "scene") -> Scene:
    """Validate a parsed TOML document and build the Scene."""
    unknown = sorted(set(data) - set(TOP_KEYS))
    if unknown:
        raise SceneError(f"unknown key {unknown[0]}; valid top-level keys and tables: {', '.join(TOP_KEYS)}")
    for key in TOP_KEYS[1:]:
        if key in data and not isinstance(data[key], dict):
            raise SceneError(f"{key} must be a table [{key}], got {data[key]!r}")
    name = data.get("name", default_name)
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise SceneError(f"name = {name!r} is not valid: use 1-64 letters, digits, '_', '-', '.', '+' "
                         "(it names the output files), starting with a letter or digit")
    sources = [k for k in ("fold", "pattern", "ridge") if k in data]
    if len(sources) > 1:
        raise SceneError(f"a scene has one of [fold], [pattern] or [ridge], not {' and '.join(sources)}")
    material = _material(data.get("material", {"preset": "thermal"}))
    fold = _build(FoldConfig, data["fold"], "fold") if "fold" in data else None
    pattern = _pattern(data["pattern"], base_dir) if "pattern" in data else None
    ridge = _build(RidgeConfig, data["ridge"], "ridge") if "ridge" in data else None
    if not sources:
        fold = FoldConfig()
    if fold is not None and fold.straight_width_mm is not None and fold.type in ("S+", "S-"):
        raise SceneError(f"fold.straight_width_mm is only used by A+/A- folds, not {fold.type}")
    _check_sprung_keys(data.get("predict", {}))
    default_want = ("ridge",) if ridge is not None else (
        ("gcode", "paths", "preview") if pattern is not None else OutputsConfig().want)
    outputs = _build(OutputsConfig, data.get("outputs", {}), "outputs",
                     extra={"want": default_want} if "want" not in data.get("outputs", {}) else None)
    if len(set(outputs.want)) != len(outputs.want):
        raise SceneError(f"outputs.want lists an output twice: {list(outputs.want)}")
    slice_config = _build(SliceConfig, data.get("slice", {}), "slice")
    printer = _printer(data.get("printer", {}))
    source = fold or pattern
    _check_width_range(slice_config, printer, source.layer_height_mm if source else 0.0,
                       layer_key="fold.layer_height_mm" if fold is not None else "pattern.layer_height_mm")
    scene = Scene(
        name=name, material=material, fold=fold, pattern=pattern, ridge=ridge,
        predict=_build(PredictConfig, data.get("predict", {}), "predict"),
        slice=slice_config, printer=printer,
        calibration=_build(CalibrationConfig, data.get("calibration", {}), "calibration"),
        outputs=outputs, base_dir=base_dir, calibration_only="calibration" in data and not sources,
        source_tables=tuple(sources),
        printer_keys=tuple(key for key in data.get("printer", {}) if key != "profile"),
    )
    _check_paths_layer(scene)
    return scene


def _check_paths_layer(scene: Scene) -> None:
    """``outputs.paths_layer`` must be a layer the scene prints (a ridge or calibration scene slices no
    pattern: the key is not used there)."""
    if scene.ridge is not None or scene.calibration_only:
        return
    if scene.outputs.paths_layer >= scene.layers:
        raise SceneError(f"outputs.paths_layer = {scene.outputs.paths_layer} but the print has {scene.layers} "
                         f"layer{'s' if scene.layers > 1 else ''}: choose 0 to {scene.layers - 1}")


def _check_width_range(s: SliceConfig, printer: PrinterProfile, layer_height_mm: float, *, layer_key: str) -> None:
    """``slice.width_range`` (multiples of the line width) must hold the nominal width, and with a printer
    that prints variable width (marlin) its narrowest line must be at least a layer high: the rounded-
    rectangle cross-section has no shape below that (found only after slicing before, without the key)."""
    from .slicer.settings import SliceSettings

    try:  # the slicer's own rule (one place), raised here where the key is named
        SliceSettings(width_range=s.width_range)
    except ValueError as exc:
        raise SceneError(f"{exc} (multiples of slice.line_width_mm; default [0.6, 1.4])") from None
    low = s.width_range[0]
    if s.variable_width and printer.dialect == "marlin":
        height = max(layer_height_mm, printer.first_layer_height_mm)
        # name the height that binds: the first layer's own can be the taller
        key = layer_key if layer_height_mm >= printer.first_layer_height_mm else "printer.first_layer_height_mm"
        if low * s.line_width_mm < height - 1e-12:
            raise SceneError(f"slice.width_range low end {low:g} x slice.line_width_mm {s.line_width_mm:g} = "
                             f"{low * s.line_width_mm:g} mm is thinner than the layer height {key} = {height:g} mm "
                             f"(marlin's cross-section needs width >= height): use width_range low >= "
                             f"{height / s.line_width_mm:.3g}")


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene file; SceneError names the key that is wrong."""
    if "\0" in str(path):
        raise SceneError(f"scene path {str(path)!r} contains a NUL byte")
    path = Path(path)
    try:
        if path.is_dir():
            raise SceneError(f"scene {path} is a folder, not a .toml file")
        raw = read_limited(path, MAX_SCENE_BYTES)
    except OSError as exc:
        raise SceneError(f"cannot read scene {path}: {exc.strerror or exc}") from None
    if raw is None:
        raise SceneError(f"scene {path} is larger than {MAX_SCENE_BYTES // 2**20} MiB: not a scene file")
    try:
        # (a byte-order mark, as some Windows editors save UTF-8, is not part of the TOML: review, it
        # was refused as "Invalid statement (at line 1, column 1)")
        data = tomllib.loads(raw.decode("utf-8-sig"))
    except UnicodeDecodeError:
        raise SceneError(f"scene {path} is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"scene {path} is not valid TOML: {exc}") from None
    except ValueError:  # an integer of more than 4300 digits: Python's int() limit, not a TOML error
        raise SceneError(f"scene {path} holds an integer of more than 4300 digits: no scene value is that "
                         "large") from None
    return scene_from_dict(data, base_dir=path.resolve().parent, default_name=_safe_stem(path.stem))


MAX_SCENE_BYTES = 16 * 2**20


READ_CHUNK_BYTES = 1 << 24  # read_limited reads a stream 16 MiB at a time


def read_limited(path: Path, limit: int) -> bytes | None:
    """The file's bytes, or None when it is longer than ``limit`` (a FIFO or /dev/zero never ends).

    A regular file is read as long as it is; a stream in chunks, so that what is held is what was read.
    ``read(limit + 1)`` reserved the whole limit at once (1 GiB for ``check``), and with little memory to
    spare ``check /dev/zero`` failed with a MemoryError instead of refusing the file; a stream that
    exhausts the memory before its end is refused as too long."""
    import os
    import stat

    with open(path, "rb") as handle:
        info = os.fstat(handle.fileno())
        if stat.S_ISREG(info.st_mode):
            size = info.st_size
            if size > limit:
                return None
            data = handle.read(size + 1)  # one byte more: a file that grew meanwhile
            return None if len(data) > limit else data
        data = bytearray()
        try:
            while len(data) <= limit:
                chunk = handle.read(min(READ_CHUNK_BYTES, limit + 1 - len(data)))
                if not chunk:
                    break
                data += chunk
        except MemoryError:
            return None
    return None if len(data) > limit else bytes(data)


def _safe_stem(stem: str) -> str:
    cleaned = re.sub(r"[^A-Za-z0-9_.+-]", "_", stem)[:64].lstrip("_.+-")
    return cleaned or "scene"


DEFAULT_SCENE_PATH = Path(__file__).parent / "data" / "default.toml"


def default_scene() -> Scene:
    return load_scene(DEFAULT_SCENE_PATH)


# ----------------------------------------------------------------------------------------------
# dump (--print-config)
def _plain(value):
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if getattr(value, f.name) is not None}
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


SPRUNG_ONLY = ("hinge_angle_deg", "hinge_stiffness")  # [predict] keys only the sprung hinge reads


def _check_sprung_keys(table) -> None:
    """The sprung hinge's own keys set for another hinge are refused: they would be silently ignored
    (fuzz round 13: hinge_stiffness with hinge = "metric")."""
    if not isinstance(table, dict):
        return  # (the table's own type error is reported by _build)
    hinge = table.get("hinge", PredictConfig().hinge)
    unused = [k for k in SPRUNG_ONLY if k in table]
    if unused and hinge != "sprung":
        raise SceneError(f"predict.{unused[0]} is only used with predict.hinge = \"sprung\", not {hinge!r}: "
                         f"remove it or set hinge = \"sprung\"")


def printer_table(profile: PrinterProfile) -> dict[str, Any]:
    """A printer profile as its [printer] table: ``profile`` (the stock name) and every key (None omitted)."""
    printer = _plain(profile)
    printer.pop("dialect")
    return {"profile": printer.pop("name"), **printer}


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    """The fully resolved scene as plain TOML-able data (None values omitted: they mean 'default')."""
    out: dict[str, Any] = {"name": scene.name}
    m = scene.material
    out["material"] = ({"preset": m.preset, "lambda_thick": m.lambda_thick} if m.preset else
                       {"lambda_par": m.lambda_par, "lambda_perp": m.lambda_perp, "lambda_thick": m.lambda_thick})
    for key in ("fold", "pattern", "ridge"):
        # a calibration print's scene carries the default fold only because every scene has a source;
        # written out, it would load back as a fold scene (audit: `run` of the dump printed an S+ fold)
        if getattr(scene, key) is not None and not (key == "fold" and scene.calibration_only):
            out[key] = _plain(getattr(scene, key))
    for key in ("predict", "slice"):
        out[key] = _plain(getattr(scene, key))
    if scene.predict.hinge != "sprung":  # (refused there on loading: see _check_sprung_keys)
        for key in SPRUNG_ONLY:
            out["predict"].pop(key)
    out["printer"] = printer_table(scene.printer)
    out["calibration"] = _plain(scene.calibration)
    out["outputs"] = _plain(scene.outputs)
    return out


def dump_scene(scene: Scene) -> str:
    import tomli_w

    return tomli_w.dumps(scene_to_dict(scene))


def flat_parameters(scene: Scene) -> dict[str, Any]:
    """Every resolved parameter as 'table.key' -> value (scalars, or flat lists), for the G-code header."""
    flat: dict[str, Any] = {}

    def walk(prefix: str, value):
        if isinstance(value, dict):
            for k, v in value.items():
                walk(f"{prefix}.{k}" if prefix else k, v)
        elif isinstance(value, list):
            flat[prefix] = list(_flatten(value))
        else:
            flat[prefix] = value

    walk("", scene_to_dict(scene))
    return flat


def _flatten(values):
    for v in values:
        if isinstance(v, list):
            yield from _flatten(v)
        else:
            yield v
