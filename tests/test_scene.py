"""The strict scene loader: defaults, round trip through --print-config, and clear rejections."""
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from icfprint.scene import (SceneError, default_scene, dump_scene, load_scene, scene_from_dict, scene_to_dict)


def test_default_scene_matches_design():
    s = default_scene()
    assert s.name == "s_plus_thermal"
    assert (s.fold.type, s.fold.width_mm, s.fold.length_mm, s.fold.layers) == ("S+", 6.5, 16.0, 4)
    assert s.material.preset == "thermal" and s.printer.name == "hyrel-30m"
    assert math.isclose(s.material.lambda_thick, 1 / (0.5 * 1.33), rel_tol=1e-15)


def test_slice_bend_budget_reaches_the_slicer_with_its_default():
    from icfprint.slicer import SliceSettings
    from icfprint.stages import slice_settings

    # unset: the slicer's automatic budget (None), which follows the field's splay
    assert slice_settings(default_scene()).bend_max_turn_deg is SliceSettings().bend_max_turn_deg is None
    assert slice_settings(scene_from_dict({"slice": {"bend_max_turn_deg": 2.5}})).bend_max_turn_deg == 2.5
    assert slice_settings(scene_from_dict({"slice": {"bend_max_turn_deg": 0}})).bend_max_turn_deg == 0.0
    with pytest.raises(SceneError, match="slice.bend_max_turn_deg must be <= 45"):
        scene_from_dict({"slice": {"bend_max_turn_deg": 90}})


def test_slice_end_overshoot_reaches_the_slicer_with_its_default():
    from icfprint.slicer import SliceSettings
    from icfprint.stages import slice_settings

    assert slice_settings(default_scene()).end_overshoot == SliceSettings().end_overshoot == 0.5
    assert slice_settings(scene_from_dict({"slice": {"end_overshoot": 0}})).end_overshoot == 0.0
    assert slice_settings(scene_from_dict({"slice": {"end_overshoot": 1}})).end_overshoot == 1.0
    for bad, message in ((-0.1, "must be >= 0"), (1.5, "must be <= 1"), (True, "must be a number")):
        with pytest.raises(SceneError, match=f"slice.end_overshoot {message}"):
            scene_from_dict({"slice": {"end_overshoot": bad}})
    quarter = scene_from_dict({"slice": {"end_overshoot": 0.25}})
    assert scene_from_dict(tomllib.loads(dump_scene(quarter)), base_dir=quarter.base_dir) == quarter


def test_slice_termination_and_insertion_ratios_reach_the_slicer():
    """Unset, the slicer's own defaults apply (0.7 / 0.7 at constant width, 0.55 with variable width);
    set, they are passed through, within the slicer's range [0.3, 1]."""
    from icfprint.stages import slice_settings

    default = slice_settings(default_scene())
    assert (default.termination, default.insertion) == (0.7, 0.7)
    variable = slice_settings(scene_from_dict({"slice": {"variable_width": True}, "printer": {"profile": "marlin"}}))
    assert (variable.termination, variable.insertion) == (0.55, 0.55)
    tuned = slice_settings(scene_from_dict({"slice": {"termination_ratio": 0.65, "insert_ratio": 0.71}}))
    assert (tuned.termination, tuned.insertion) == (0.65, 0.71)
    alone = slice_settings(scene_from_dict({"slice": {"termination_ratio": 0.65}}))
    assert (alone.termination, alone.insertion) == (0.65, 0.65)
    for bad, message in ((0.2, "must be >= 0.3"), (1.5, "must be <= 1.0"), (True, "must be a number")):
        with pytest.raises(SceneError, match=f"slice.termination_ratio {message}"):
            scene_from_dict({"slice": {"termination_ratio": bad}})
    with pytest.raises(SceneError, match="slice.insert_ratio"):
        scene_from_dict({"slice": {"insert_ratio": 0.1}})
    gap = slice_settings(scene_from_dict({"slice": {"gap_ratio": 0.7}}))
    assert (default.gap_extension, gap.gap_extension) == (0.73, 0.7)
    with pytest.raises(SceneError, match="slice.gap_ratio"):
        scene_from_dict({"slice": {"gap_ratio": 1.5}})
    splayed = slice_settings(scene_from_dict({"slice": {"splay_insert_ratio": 0.85}}))
    assert (default.splayed_insertion, variable.splayed_insertion, splayed.splayed_insertion) == (0.8, 0.55, 0.85)
    with pytest.raises(SceneError, match="slice.splay_insert_ratio"):
        scene_from_dict({"slice": {"splay_insert_ratio": 0.2}})
    # dumped and reloaded, set or unset
    for scene in (default_scene(), scene_from_dict({"slice": {"termination_ratio": 0.65}}),
                  scene_from_dict({"slice": {"splay_insert_ratio": 0.85}})):
        assert scene_from_dict(tomllib.loads(dump_scene(scene)), base_dir=scene.base_dir) == scene


def test_edge_contour_angle_is_a_scene_key():
    """[slice] edge_max_error_deg: unset, the slicer's 15 deg; set, passed through (0 = no contours);
    validated within [0, 90]; dumped and reloaded. End to end on a uniform field at 5 deg to a 3 x 1 mm
    rectangle's long edges, which gets contour lines along them by default: at 0 it gets none, and its
    mean error (independently: the angle of every printed segment against 5 deg) falls under 1 deg."""
    from icfprint.slicer import SliceSettings, slice_field
    from icfprint.stages import run_geometry, slice_settings

    assert slice_settings(default_scene()).edge_max_error_deg == SliceSettings().edge_max_error_deg == 15.0
    body = {"pattern": {"kind": "uniform", "angle_deg": 5.0, "shape": {"kind": "rect", "size_mm": [3.0, 1.0]}}}
    off = scene_from_dict({**body, "slice": {"edge_max_error_deg": 0.0}})
    assert slice_settings(off).edge_max_error_deg == 0.0
    with pytest.raises(SceneError, match="slice.edge_max_error_deg must be <= 90"):
        scene_from_dict({"slice": {"edge_max_error_deg": 91.0}})
    assert scene_from_dict(tomllib.loads(dump_scene(off)), base_dir=off.base_dir) == off

    def mean_error_deg(scene):
        tp = slice_field(run_geometry(scene, {}), slice_settings(scene))
        seg = np.diff(tp.points, axis=0)[tp.segment_mask()]
        length = np.hypot(seg[:, 0], seg[:, 1])
        err = np.abs((np.degrees(np.arctan2(seg[:, 1], seg[:, 0])) - 5.0 + 90.0) % 180.0 - 90.0)
        return float(err @ length / length.sum())

    assert mean_error_deg(scene_from_dict(body)) > 1.5  # measured 2.5: contours at 5 deg
    assert mean_error_deg(off) < 1.0  # measured 0.6


def test_serpentine_is_a_scene_key_that_reaches_the_g_code():
    """[slice] serpentine: off by default, validated as a boolean, dumped and reloaded. End to end on a
    uniform strip with lines across it, read back from the written G-code by the independent parser
    (gcodeparser): with it the printer travels between far fewer paths (a travel is a G0 between two
    printing runs), and every printing move stays inside the part's outline on the bed."""
    from gcodeparser import parse_gcode_lines

    from icfprint.stages import run_geometry, run_plan, slice_settings
    from icfprint.slicer import slice_field

    assert slice_settings(default_scene()).serpentine is False
    with pytest.raises(SceneError, match="slice.serpentine"):
        scene_from_dict({"slice": {"serpentine": "yes"}})
    body = {"pattern": {"kind": "uniform", "angle_deg": 90.0, "shape": {"kind": "rect", "size_mm": [6.0, 2.0]}},
            "printer": {"profile": "marlin"}}
    on = scene_from_dict({**body, "slice": {"serpentine": True}})
    assert slice_settings(on).serpentine is True
    assert scene_from_dict(tomllib.loads(dump_scene(on)), base_dir=on.base_dir) == on

    def travels_and_extents(scene):
        tp = slice_field(run_geometry(scene, {}), slice_settings(scene))
        _, text = run_plan(scene, {"slice": {"toolpaths": tp}})
        travels, printing, pos, extruded = 0, [], [0.0, 0.0], False
        for line in parse_gcode_lines(text, include_comments=False):
            cmd = f"{line.command[0]}{line.command[1]}"
            if cmd not in ("G0", "G1"):
                continue
            new = [float(line.params.get(a, p)) for a, p in zip("XY", pos)]
            moving = new != pos
            if cmd == "G1" and float(line.params.get("E", 0.0)) > 0.0 and moving:
                printing.append(new)
                extruded = True
            elif cmd == "G0" and moving and extruded:
                travels += 1
                extruded = False
            pos = new
        return travels, np.ptp(np.array(printing), axis=0), tp.n_paths

    plain_travels, plain_extent, plain_paths = travels_and_extents(scene_from_dict(body))
    travels, extent, paths = travels_and_extents(on)
    assert plain_travels == plain_paths - 1 and travels == paths - 1
    assert paths <= 0.2 * plain_paths
    # the turns run along the edges (centre lines on them): the printed centre lines span the part's
    # height edge to edge and its length less a line width (the outer lines half a width in), as without
    assert np.allclose(extent, plain_extent, atol=1e-3) and np.allclose(extent, [6.0 - 0.2, 2.0], atol=1e-3)


def test_swelling_thickness_defaults_to_lambda_perp_and_can_be_overridden():
    s = scene_from_dict({"material": {"preset": "swelling"}})
    assert (s.material.lambda_par, s.material.lambda_perp, s.material.lambda_thick) == (0.9, 2.4, 2.4)
    s = scene_from_dict({"material": {"preset": "swelling", "lambda_thick": 2.2}})
    assert s.material.lambda_thick == 2.2


def test_lambda_thick_alone_overrides_the_default_preset_and_the_report_says_it_was_given():
    """Review: [material] lambda_thick = 0.5 alone was refused ("lambda_par is missing"), though preset
    defaults to "thermal"; and an overridden lambda_thick was reported with the preset's rule as its note."""
    from icfprint.materials import thickness_note

    s = scene_from_dict({"material": {"lambda_thick": 0.5}})
    assert (s.material.preset, s.material.lambda_par, s.material.lambda_thick) == ("thermal", 0.5, 0.5)
    assert thickness_note(s.material).startswith("lambda_thick given in the scene (the default would be 1.50376")
    assert thickness_note(scene_from_dict({"material": {"preset": "swelling"}}).material).startswith(
        "lambda_thick defaults to lambda_perp")
    custom = scene_from_dict({"material": {"lambda_par": 0.8, "lambda_perp": 1.0}}).material
    assert thickness_note(custom).startswith("lambda_thick defaults to 1/(lambda_par*lambda_perp)")
    with pytest.raises(SceneError, match="material.lambda_perp is missing"):
        scene_from_dict({"material": {"lambda_par": 0.8, "lambda_thick": 1.0}})


def test_a_scene_saved_with_a_byte_order_mark_loads(tmp_path):
    """Review: a UTF-8 file with a BOM (as some Windows editors save it) was refused as invalid TOML."""
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbfname = \"bom\"\n")
    assert load_scene(path).name == "bom"


def test_custom_material_is_incompressible_by_default_and_equal_stretches_are_legal():
    s = scene_from_dict({"material": {"lambda_par": 0.8, "lambda_perp": 0.8}})
    assert math.isclose(s.material.lambda_thick, 1 / 0.64)


def test_a_derived_thickness_stretch_out_of_range_names_the_keys_the_scene_has():
    """Audit: lambda_par = 0.009, lambda_perp = 1 was refused as "material.lambda_thick must be <= 100",
    a key the scene does not have; given, lambda_thick is still checked by its own name."""
    with pytest.raises(SceneError, match=r"material\.lambda_par and material\.lambda_perp: .* = 111\.1, must be <= 100"):
        scene_from_dict({"material": {"lambda_par": 0.009, "lambda_perp": 1.0}})
    s = scene_from_dict({"material": {"lambda_par": 0.009, "lambda_perp": 1.0, "lambda_thick": 50.0}})
    assert s.material.lambda_thick == 50.0
    with pytest.raises(SceneError, match=r"material\.lambda_thick must be <= 100"):
        scene_from_dict({"material": {"lambda_par": 0.5, "lambda_perp": 1.0, "lambda_thick": 101.0}})


@pytest.mark.parametrize("scene", [
    default_scene(),
    scene_from_dict({"name": "a-", "fold": {"type": "A-", "straight_width_mm": 3}, "printer": {"profile": "marlin", "origin_mm": [50, 60]}}),
    scene_from_dict({"pattern": {"kind": "uniform", "angle_deg": 30, "shape": {"kind": "polygon", "points_mm": [[0, 0], [4, 0], [0, 3]]}}}),
    scene_from_dict({"ridge": {"radius_mm": 2.0, "alpha_deg": [20.7, 20.7]}}),
    scene_from_dict({"material": {"lambda_par": 0.7, "lambda_perp": 1.2, "lambda_thick": 1.1}}),
    scene_from_dict({"pattern": {"kind": "azimuthal", "centre_mm": [5, 2.5], "shape": {"kind": "rect", "size_mm": [10, 5]}}}),
])
def test_print_config_round_trips(scene):
    text = dump_scene(scene)
    again = scene_from_dict(tomllib.loads(text), base_dir=scene.base_dir)
    assert scene_to_dict(again) == scene_to_dict(scene)
    assert again == scene


@pytest.mark.parametrize("data, needle", [
    ({"fold": {"widht_mm": 3}}, "unknown key fold.widht_mm; valid keys of [fold]: layer_height_mm, layers, length_mm"),
    ({"colour": 1}, "unknown key colour; valid top-level keys"),
    ({"fold": {"type": "S*"}}, "fold.type = 'S*' is not valid; choose one of: S+, S-, A+, A-"),
    ({"fold": {"width_mm": -1}}, "fold.width_mm must be > 0"),
    ({"fold": {"width_mm": "6"}}, "fold.width_mm must be a number"),
    ({"fold": {"width_mm": float("nan")}}, "fold.width_mm must be a finite number > 0 and <= 500"),
    ({"fold": {"width_mm": float("inf")}}, "fold.width_mm must be a finite number > 0 and <= 500"),
    ({"fold": {"layers": 0}}, "fold.layers must be >= 1"),
    ({"fold": {"layers": 2.5}}, "fold.layers must be an integer"),
    ({"fold": {"layers": True}}, "fold.layers must be an integer"),
    ({"material": {"preset": "cold"}}, "material.preset = 'cold' is not valid; choose one of: thermal, swelling"),
    ({"material": {"lambda_par": 0.5}}, "material.lambda_perp is missing"),
    ({"material": {"lambda_par": 0, "lambda_perp": 1}}, "material.lambda_par must be > 0"),
    ({"predict": {"hinge": "glued"}}, "predict.hinge = 'glued' is not valid; choose one of: free, sprung, metric, shell, auto"),
    ({"printer": {"profile": "prusa"}}, "printer.profile = 'prusa' is not valid; choose one of: hyrel-30m, marlin"),
    ({"printer": {"print_speed_mm_s": -4}}, "printer.print_speed_mm_s must be >= 0.01"),
    ({"printer": {"print_speed_mm_s": 1e300}}, "printer.print_speed_mm_s must be <= 1000"),
    ({"pattern": {"kind": "radial", "shape": {"kind": "disk", "radius_mm": 1, "size_mm": [1, 2]}}}, "pattern.shape.size_mm is not used"),
    ({"pattern": {"kind": "uniform", "shape": {"kind": "polygon", "points_mm": [[0, 0], [2, 2], [2, 0], [0, 2]]}}}, "pattern.shape.points_mm is not a simple polygon"),
    ({"printer": {"nozle_temp_c": 80}}, "unknown key printer.nozle_temp_c; valid keys of [printer]: profile"),
    ({"outputs": {"want": ["gcode", "stl"]}}, "outputs.want[1] = 'stl' is not valid; choose one of: prediction"),
    ({"fold": {}, "pattern": {}}, "one of [fold], [pattern] or [ridge]"),
    ({"pattern": {"kind": "grid"}}, "pattern.file is required"),
    ({"pattern": {"kind": "grid", "file": "nope.npz"}}, "nope.npz does not exist"),
    ({"pattern": {"kind": "radial", "shape": {"kind": "disk"}}}, "pattern.shape.radius_mm is required"),
    ({"name": "../etc"}, "name = '../etc' is not valid"),
    ({"name": "x" * 200}, "is not valid"),
    ({"slice": {"width_range": [0.6]}}, "slice.width_range must be a list of 2 values"),
    # found by the third fuzz round: accepted here and refused only after slicing, without the key
    ({"slice": {"width_range": [1.2, 1.4]}}, "slice.width_range must satisfy 0 < low <= 1 <= high <= 10, got (1.2, 1.4)"),
    ({"slice": {"variable_width": True, "width_range": [0.3, 1.0]}, "printer": {"profile": "marlin"}},
     "slice.width_range low end 0.3 x slice.line_width_mm 0.2 = 0.06 mm is thinner than the layer height "
     "fold.layer_height_mm = 0.1 mm (marlin's cross-section needs width >= height): use width_range low >= 0.5"),
    # the first layer's height binds when it is the taller one, and is the key named
    ({"slice": {"variable_width": True, "width_range": [0.6, 1.0]},
      "printer": {"profile": "marlin", "first_layer_height_mm": 0.15}},
     "thinner than the layer height printer.first_layer_height_mm = 0.15 mm"),
    ({"pattern": {"kind": "radial", "shape": {"kind": "disk", "radius_mm": 2}, "layer_height_mm": 0.15},
      "slice": {"variable_width": True}, "printer": {"profile": "marlin"}},
     "thinner than the layer height pattern.layer_height_mm = 0.15 mm"),
    ({"fold": {"type": "S+", "straight_width_mm": 2}}, "only used by A+/A- folds"),
    ({"fold": 3}, "fold must be a table"),
    ({"fold": {"layers": 4}, "outputs": {"paths_layer": 4}},
     "outputs.paths_layer = 4 but the print has 4 layers: choose 0 to 3"),
    ({"pattern": {"kind": "radial", "shape": {"kind": "disk", "radius_mm": 2}}, "outputs": {"paths_layer": 1}},
     "outputs.paths_layer = 1 but the print has 1 layer: choose 0 to 0"),
    ({"outputs": {"paths_colour": "red"}}, "outputs.paths_colour = 'red' is not valid; choose one of: error, angle"),
])
def test_bad_scenes_name_the_key(data, needle):
    with pytest.raises(SceneError) as info:
        scene_from_dict(data)
    assert needle in str(info.value)


def test_paths_layer_is_checked_only_where_a_pattern_is_sliced():
    """A ridge or calibration scene slices no pattern, so outputs.paths_layer is not used there; a fold
    with four layers takes 0 to 3."""
    assert scene_from_dict({"ridge": {}, "outputs": {"paths_layer": 1}}).outputs.paths_layer == 1
    assert scene_from_dict({"calibration": {}, "outputs": {"paths_layer": 3}}).calibration_only
    assert scene_from_dict({"fold": {"layers": 4}, "outputs": {"paths_layer": 3}}).outputs.paths_layer == 3


def test_a_thin_width_range_is_fine_where_one_width_is_printed():
    # hyrel-30m prints constant width (the variable widths are never printed), and constant width
    # never uses the range
    for extra in ({"printer": {"profile": "hyrel-30m"}}, {"printer": {"profile": "marlin"}}):
        scene = scene_from_dict({"slice": {"variable_width": extra["printer"]["profile"] == "hyrel-30m",
                                           "width_range": [0.3, 1.0]}, **extra})
        assert scene.slice.width_range == (0.3, 1.0)


def test_load_scene_file_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[fold\ntype = 1")
    with pytest.raises(SceneError, match="not valid TOML"):
        load_scene(bad)
    with pytest.raises(SceneError, match="cannot read scene"):
        load_scene(tmp_path / "missing.toml")
    with pytest.raises(SceneError, match="is a folder"):
        load_scene(tmp_path)


def test_relative_grid_path_resolves_from_scene_folder(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "p.npz").write_bytes(b"")
    scene_file = tmp_path / "sub" / "s.toml"
    scene_file.write_text('[pattern]\nkind = "grid"\nfile = "p.npz"\n')
    s = load_scene(scene_file)
    assert s.pattern.file == str((tmp_path / "sub" / "p.npz").resolve())
    assert s.name == "s"


toml_scalars = st.one_of(st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True),
                         st.text(max_size=20), st.booleans(), st.lists(st.integers(-5, 5), max_size=3))


@settings(max_examples=300, deadline=None)
@given(table=st.sampled_from(["fold", "predict", "slice", "printer", "calibration", "material", "ridge", "outputs"]),
       key=st.sampled_from(["type", "width_mm", "layers", "hinge", "tolerance", "spacing_mm", "profile",
                            "print_speed_mm_s", "speeds_mm_s", "preset", "lambda_par", "alpha_deg", "want", "zzz"]),
       value=toml_scalars)
def test_hostile_values_give_scene_error_or_a_valid_scene(table, key, value):
    try:
        scene = scene_from_dict({table: {key: value}})
    except SceneError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    # accepted: it must survive the round trip, and every number in it must be finite
    assert scene_from_dict(tomllib.loads(dump_scene(scene))) == scene


def test_every_numeric_printer_field_has_bounds():
    """A [printer] override is range-checked from scene._PRINTER_BOUNDS; a numeric profile field added
    without an entry would take any value (only booleans need none)."""
    import dataclasses
    import typing

    from icfprint.gcode.profiles import PrinterProfile
    from icfprint.scene import _PRINTER_BOUNDS

    hints = typing.get_type_hints(PrinterProfile)
    unbounded = [f.name for f in dataclasses.fields(PrinterProfile)
                 if f.name not in ("name", "dialect", *_PRINTER_BOUNDS) and hints[f.name] is not bool]
    assert unbounded == []


def test_sprung_hinge_keys_are_refused_for_another_hinge():
    """Fuzz round 13: hinge_stiffness with hinge = "metric" was accepted and silently ignored. Refused,
    naming the key and the hinge; with hinge = "sprung" accepted; dumped scenes of other hinges leave the
    two keys out, so --print-config still loads back."""
    with pytest.raises(SceneError, match='predict.hinge_stiffness is only used with predict.hinge = "sprung", not \'metric\''):
        scene_from_dict({"predict": {"hinge": "metric", "hinge_stiffness": 0.5}})
    with pytest.raises(SceneError, match="predict.hinge_angle_deg"):
        scene_from_dict({"predict": {"hinge_angle_deg": 120.0}})  # the default hinge is metric
    sprung = scene_from_dict({"predict": {"hinge": "sprung", "hinge_stiffness": 0.5, "hinge_angle_deg": 120.0}})
    assert (sprung.predict.hinge_stiffness, sprung.predict.hinge_angle_deg) == (0.5, 120.0)
    for scene in (sprung, default_scene()):
        assert scene_from_dict(tomllib.loads(dump_scene(scene)), base_dir=scene.base_dir) == scene
    assert "hinge_stiffness" not in dump_scene(default_scene())


def test_pattern_keys_the_kind_never_reads_are_refused():
    """CLI fuzz: angle_deg on a radial or arc-strip pattern and a shape on a grid pattern were accepted
    and had no effect (the G-code moves identical with and without them). They are refused as
    pattern.file on other kinds is; angle_deg = 0, which a dumped scene writes for every kind, passes."""
    for kind in ("radial", "azimuthal", "arc_strip"):
        with pytest.raises(SceneError, match="pattern.angle_deg is only used with kind = 'uniform'"):
            scene_from_dict({"pattern": {"kind": kind, "angle_deg": 45}})
        scene = scene_from_dict({"pattern": {"kind": kind, "angle_deg": 0}})
        assert scene_from_dict(tomllib.loads(dump_scene(scene)), base_dir=scene.base_dir) == scene
    grid = Path(__file__).resolve().parents[1] / "patterns" / "vector_slicer_arc_strip"
    with pytest.raises(SceneError, match="pattern.shape is not used with kind = 'grid'"):
        scene_from_dict({"pattern": {"kind": "grid", "file": str(grid), "shape": {"kind": "disk", "radius_mm": 1}}})


def test_a_radial_or_azimuthal_pattern_is_centred_where_centre_mm_says():
    """A scene's rect has its corner at the origin, where the defect sat (a radial 10 mm square printed
    a quarter fan from its corner): centre_mm moves it. The director is checked against atan2 about the
    given centre; other kinds refuse the key, as they refuse angle_deg."""
    from icfprint.stages import pattern_field

    for kind, turn in (("radial", 0.0), ("azimuthal", 0.5 * math.pi)):
        scene = scene_from_dict({"pattern": {"kind": kind, "centre_mm": [5.0, 4.0],
                                             "shape": {"kind": "rect", "size_mm": [10.0, 8.0]}}})
        field = pattern_field(scene)
        x, y = np.array([6.0, 5.0, 2.0, 9.0]), np.array([4.0, 7.0, 1.0, 6.5])
        expected = np.mod(np.arctan2(y - 4.0, x - 5.0) + turn + 0.5 * np.pi, np.pi) - 0.5 * np.pi
        got = np.mod(np.asarray(field.angle(x, y)) + 0.5 * np.pi, np.pi) - 0.5 * np.pi
        assert np.allclose(got, expected, atol=1e-12)
    with pytest.raises(SceneError, match="pattern.centre_mm is only used with kind = 'radial' or 'azimuthal'"):
        scene_from_dict({"pattern": {"kind": "uniform", "centre_mm": [1.0, 0.0]}})


def test_a_hole_along_the_outline_is_refused_when_the_scene_loads():
    """Review: a hole sharing an edge with the outline passed the loader (contains() takes it) and the
    geometry stage then refused a self-intersecting polygon; one touching the outline at a point is a
    valid polygon and loads."""
    square = [[0, 0], [10, 0], [10, 10], [0, 10]]
    with pytest.raises(SceneError, match=r"pattern\.shape\.holes_mm\[0\] must be"):
        scene_from_dict({"pattern": {"kind": "uniform", "shape": {"kind": "polygon", "points_mm": square,
                                                                  "holes_mm": [[[0, 4], [2, 4], [2, 6], [0, 6]]]}}})
    scene_from_dict({"pattern": {"kind": "uniform", "shape": {"kind": "polygon", "points_mm": square,
                                                              "holes_mm": [[[0, 5], [2, 4], [2, 6]]]}}})
