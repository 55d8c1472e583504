"""Hostile input to every command: malformed, extreme and nonsensical scenes, files and arguments.

The contract (README "Commands"): bad input exits with status 2 and ONE line on stderr that starts with
``error:`` and names the bad key or argument; never a traceback, never status 1 (that means "internal
failure"), never a partial output file, and a failed run leaves files of an earlier run byte-identical.

How the CLI is driven: ``icfprint.cli.main(argv)`` in-process, with stdout/stderr captured and Python's
default warning display restored (pytest records warnings, a user's terminal prints them: a RuntimeWarning
on stderr breaks the one-line rule). Every call runs under an address-space limit and an alarm, so that a
scene that asks for a 500 GiB array or an endless computation fails this test instead of the machine.

Known bugs are ``xfail(strict=True, reason="BUG: ...")``: the test states the wanted behaviour and turns red
(XPASS) when the bug is fixed, so the marker must then go.
"""
from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import json
import math
import os
import re
import resource
import shutil
import signal
import sys
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, assume, given, settings, strategies as st

from icfprint.cli import main
from icfprint.scene import SceneError, dump_scene, load_scene, scene_from_dict

ROOT = Path(__file__).resolve().parents[1]
VECTOR_SLICER_FOLDER = ROOT / "patterns" / "vector_slicer_arc_strip"

# A scene that slices in a fraction of a second: 3 x 1 mm uniform rectangle, G-code and paths only.
SMALL_BODY = ('[pattern]\nkind = "uniform"\nshape = { kind = "rect", size_mm = [3.0, 1.0] }\n'
              '[outputs]\nwant = ["gcode", "paths"]\n')
SMALL = 'name = "small"\n' + SMALL_BODY

# Hypothesis: few examples (each may run a pipeline), no deadline (the machine is shared and noisy), and
# derandomized so that the suite is reproducible; HARDENING_EXPLORE=N runs N random examples per property
# instead (how the bugs marked below were found).
_EXPLORE = int(os.environ.get("HARDENING_EXPLORE", "0"))
_COMMON = dict(deadline=None, derandomize=not _EXPLORE, database=None,
               suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
FAST = settings(max_examples=_EXPLORE or 60, **_COMMON)
SLOWER = settings(max_examples=_EXPLORE or 15, **_COMMON)


# ---------------------------------------------------------------------------------------------- harness
class _TimedOut(BaseException):
    """Raised by the alarm; a BaseException so that the CLI's `except Exception` cannot swallow it."""


def _vm_bytes() -> int:
    with open("/proc/self/status") as handle:
        for line in handle:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    return 0


@contextlib.contextmanager
def _limits(seconds: int, extra_bytes: int):
    """Address-space cap (current size + extra) and a wall-clock alarm around one CLI call."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    cap = _vm_bytes() + extra_bytes
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))

    def ring(signum, frame):
        raise _TimedOut(f"CLI call took more than {seconds} s")

    previous = signal.signal(signal.SIGALRM, ring)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


@contextlib.contextmanager
def _warnings_as_a_terminal_shows_them():
    """Undo pytest's warning capture for the call: warnings go to stderr as in a real `icfprint` process.

    Python's default filters: show each warning ("default"; "always" here, since the registry of an earlier
    test would hide a repeat), except the categories a release build ignores.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        for quiet in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
            warnings.simplefilter("ignore", quiet)

        def show(message, category, filename, lineno, file=None, line=None):
            sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))

        warnings.showwarning = show
        yield


def cli(argv, *, seconds: int = 40, extra_bytes: int = 3 << 30) -> tuple[int, str, str]:
    """Run `icfprint ARGV` in-process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    try:
        with _limits(seconds, extra_bytes), _warnings_as_a_terminal_shows_them(), \
                contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main([str(a) for a in argv])
    except _TimedOut as exc:
        raise AssertionError(f"icfprint {' '.join(map(str, argv))}: {exc}") from None
    return code, out.getvalue(), err.getvalue()


def assert_bad_input(code: int, err: str, needles=()) -> None:
    """Exit 2, exactly one stderr line `error: ...` naming one of `needles` (key, argument or file)."""
    assert "Traceback" not in err, err
    assert code == 2, f"exit {code}, expected 2 (bad input): {err!r}"
    assert err.startswith("error: ") and err.endswith("\n") and err.count("\n") == 1, (
        f"stderr must be one line starting 'error:', got {err!r}")
    assert "internal failure" not in err, err
    if needles:
        assert any(n in err for n in needles), f"message does not name any of {list(needles)}: {err!r}"


def snapshot(folder: Path) -> dict[str, str]:
    """name -> sha256 of every entry (hidden temporary files included; a folder shows as 'DIR')."""
    if not folder.exists():
        return {}
    return {p.name: (hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "DIR")
            for p in sorted(folder.iterdir())}


def strict_json(text: str):
    """JSON that a strict reader accepts (no NaN/Infinity, which json.dumps would happily write)."""
    def reject(constant):
        raise ValueError(f"non-standard JSON constant {constant}")
    return json.loads(text, parse_constant=reject)


@pytest.fixture(scope="module")
def good_small_run(tmp_path_factory):
    """The small scene run once into a folder; tests copy it and run a bad scene over the copy."""
    base = tmp_path_factory.mktemp("good")
    scene = base / "small.toml"
    scene.write_text(SMALL)
    out = base / "out"
    code, _, err = cli(["run", scene, "--out", out])
    assert code == 0, err
    assert {"small.json", "small.gcode", "small_paths.png"} <= set(snapshot(out))
    return out


@pytest.fixture
def earlier_output(good_small_run, tmp_path):
    """A fresh copy of the good run's folder and its snapshot."""
    out = tmp_path / "out"
    shutil.copytree(good_small_run, out)
    return out, snapshot(out)


# Bugs this file found that are still open (the rest are fixed and run as plain regression tests).
STILL_OPEN: set[str] = set()


def xfail(reason: str):
    return pytest.mark.xfail(strict=True, reason="BUG: " + reason)


# ---------------------------------------------------------------------------------------------- scene loader
# Keys from the README's scene table, plus garbage. Values: everything TOML can carry.
TABLE_KEYS = {
    "material": ["preset", "lambda_par", "lambda_perp", "lambda_thick"],
    "fold": ["type", "width_mm", "straight_width_mm", "length_mm", "layers", "layer_height_mm"],
    "pattern": ["kind", "angle_deg", "shape", "file", "layers", "layer_height_mm"],
    "ridge": ["radius_mm", "thickness_mm", "alpha_deg"],
    "predict": ["hinge", "hinge_angle_deg", "hinge_stiffness", "flank", "ridge", "tolerance", "model_tolerance"],
    "slice": ["line_width_mm", "spacing_mm", "min_path_mm", "variable_width", "width_range", "alternate_offset"],
    "printer": ["profile", "origin_mm", "bed_size_mm", "print_speed_mm_s", "nozzle_temp_c", "tool"],
    "calibration": ["speeds_mm_s", "spacings_mm", "priming_s", "sample_mm", "gap_mm"],
    "outputs": ["want"],
}
GARBAGE_KEYS = st.text(min_size=1, max_size=12)
hostile_floats = st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, -0.0, -1.0, 1e-300,
                                  5e-324, 1e308, 2.0 ** 63])
hostile_ints = st.sampled_from([0, -1, 2 ** 63 - 1, -(2 ** 63), 10 ** 30])
hostile_text = st.sampled_from(["", "S+\n", "../x", "a/b", "x" * 300, "nan", "thermal\x00", "S+ ", "é"])
scalars = st.one_of(hostile_floats, hostile_ints, hostile_text, st.booleans(),
                    st.floats(allow_nan=True, allow_infinity=True), st.integers(), st.text(max_size=8),
                    st.datetimes())
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                      max_leaves=8)
# a plausible-looking value for each key, so that some documents get past the first check
plausible = st.one_of(st.sampled_from(["S+", "A-", "thermal", "swelling", "grid", "disk", "rect", "polygon",
                                       "uniform", "radial", "metric", "shell", "fe", "gcode", "marlin"]),
                      st.floats(min_value=-5, max_value=50), st.integers(-3, 20),
                      st.lists(st.floats(min_value=-2, max_value=20), min_size=1, max_size=3),
                      st.fixed_dictionaries({"kind": st.sampled_from(["disk", "rect", "polygon", "x"]),
                                             "radius_mm": st.floats(-1, 5), "size_mm": st.lists(st.floats(-1, 5))}))


@st.composite
def scene_documents(draw):
    doc = {}
    for table in draw(st.lists(st.sampled_from(sorted(TABLE_KEYS)), max_size=3, unique=True)):
        keys = draw(st.lists(st.one_of(st.sampled_from(TABLE_KEYS[table]), GARBAGE_KEYS), max_size=3,
                             unique=True))
        doc[table] = {k: draw(st.one_of(plausible, values)) for k in keys}
    if draw(st.booleans()):
        doc["name"] = draw(st.one_of(st.text(max_size=70), values))
    if draw(st.integers(0, 9)) == 0:
        doc[draw(GARBAGE_KEYS)] = draw(values)
    return doc


def _dotted_keys(doc, prefix=""):
    for key, value in doc.items():
        dotted = f"{prefix}.{key}" if prefix else str(key)
        yield dotted
        if isinstance(value, dict):
            yield from _dotted_keys(value, dotted)


@FAST
@given(doc=scene_documents())
def test_loader_accepts_or_rejects_naming_a_key(doc, tmp_path):
    """Any document: a Scene, or a SceneError (never another exception) naming a key the document has."""
    try:
        scene = scene_from_dict(doc, base_dir=tmp_path)
    except SceneError as exc:
        message = str(exc)
        assert "\n" not in " ".join(message.split()), message
        # The loader names the bad key as table.key (or the table, for cross-key rules).
        named = [k for k in _dotted_keys(doc) if k in message] + [f"[{t}]" for t in doc if f"[{t}]" in message]
        assert named, f"{message!r} names none of the document's keys {list(_dotted_keys(doc))}"
        return
    # What loaded prints back (--print-config) as TOML that loads to the same scene.
    again = scene_from_dict(tomllib.loads(dump_scene(scene)), base_dir=tmp_path)
    assert again == scene


@st.composite
def valid_documents(draw):
    """Scenes inside every documented range (README scene table), edges included."""
    pos = lambda hi: st.floats(min_value=1e-6, max_value=hi, allow_subnormal=False)  # noqa: E731
    doc = {"name": draw(st.from_regex(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}", fullmatch=True))}
    if draw(st.booleans()):
        doc["material"] = {"preset": draw(st.sampled_from(["thermal", "swelling"]))}
    else:
        doc["material"] = {"lambda_par": draw(pos(100)), "lambda_perp": draw(pos(100))}
        if draw(st.booleans()):
            doc["material"]["lambda_thick"] = draw(pos(100))
        else:  # the incompressible default 1/(lambda_par lambda_perp) must itself be in (0, 100]
            assume(doc["material"]["lambda_par"] * doc["material"]["lambda_perp"] >= 0.01)
    source = draw(st.sampled_from(["fold", "pattern", "ridge", None]))
    if source == "fold":
        doc["fold"] = {"type": draw(st.sampled_from(["S+", "S-", "A+", "A-"])), "width_mm": draw(pos(500)),
                       "length_mm": draw(pos(500)), "layers": draw(st.integers(1, 1000)),
                       "layer_height_mm": draw(pos(10))}
        if doc["fold"]["type"].startswith("A") and draw(st.booleans()):
            doc["fold"]["straight_width_mm"] = draw(pos(500))
    elif source == "pattern":
        kind = draw(st.sampled_from(["radial", "azimuthal", "uniform", "arc_strip"]))
        shape = draw(st.sampled_from(
            [{"kind": "rect", "size_mm": [2.0, 1.0]}] if kind == "arc_strip" else
            [{"kind": "disk", "radius_mm": 3.0}, {"kind": "rect", "size_mm": [2.0, 1.0]},
             {"kind": "polygon", "points_mm": [[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]]},
             {"kind": "polygon", "points_mm": [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]],
              "holes_mm": [[[1.0, 1.0], [2.0, 1.0], [2.0, 2.0]]]}]))
        doc["pattern"] = {"kind": kind, "shape": shape, "layers": draw(st.integers(1, 1000))}
        if kind == "uniform":
            doc["pattern"]["angle_deg"] = draw(st.floats(-360, 360))
    elif source == "ridge":
        doc["ridge"] = {"radius_mm": draw(pos(1e4)), "thickness_mm": draw(pos(1e3)),
                        "alpha_deg": [draw(st.floats(1e-3, 180)), draw(st.floats(1e-3, 180))]}
    doc["predict"] = {"hinge": draw(st.sampled_from(["free", "sprung", "metric", "shell", "auto"])),
                      "ridge": draw(st.sampled_from(["none", "analytic", "thin", "fe", "auto"])),
                      "tolerance": draw(st.floats(1e-7, 0.1))}
    if doc["predict"]["hinge"] == "sprung":  # (the sprung hinge's own key, refused for the others)
        doc["predict"]["hinge_angle_deg"] = draw(st.floats(0, 360))
    doc["slice"] = {"line_width_mm": draw(pos(10)), "spacing_mm": draw(pos(10)),
                    "variable_width": draw(st.booleans()), "alternate_offset": draw(st.booleans())}
    doc["printer"] = {"profile": draw(st.sampled_from(["hyrel-30m", "marlin"]))}
    if doc["printer"]["profile"] == "marlin" and doc["slice"]["variable_width"]:
        # marlin prints the variable widths: the narrowest (0.6 x line width) must be a layer high
        # (0.1 mm for the first layer, and every layer height drawn above is <= its source's)
        source = doc.get("fold") or doc.get("pattern") or {}
        needed = max(0.1, source.get("layer_height_mm", 0.1)) / 0.6
        if needed <= 10.0:
            doc["slice"]["line_width_mm"] = max(doc["slice"]["line_width_mm"], needed)
        else:
            doc["slice"]["variable_width"] = False
    if draw(st.booleans()):
        doc["printer"]["origin_mm"] = [draw(st.floats(-1e4, 1e4)), draw(st.floats(-1e4, 1e4))]
    doc["calibration"] = {"speeds_mm_s": draw(st.lists(st.floats(0.01, 1000), min_size=1, max_size=4))}
    doc["outputs"] = {"want": draw(st.lists(st.sampled_from(["prediction", "ridge", "mesh", "preview", "paths",
                                                              "gcode"]), min_size=1, unique=True))}
    return doc


@FAST
@given(doc=valid_documents())
def test_print_config_of_any_valid_scene_loads_back_to_it(doc, tmp_path_factory):
    """`run SCENE --print-config` prints TOML that loads to the same scene; `--explain` runs nothing
    and exits 2 only where the run would refuse the scene."""
    tmp = tmp_path_factory.mktemp("cfg")
    scene_file = tmp / "scene.toml"
    scene_file.write_text(tomli_w.dumps(doc))
    scene = load_scene(scene_file)  # every value is inside a documented range: must load
    code, out, err = cli(["run", scene_file, "--print-config"])
    assert code == 0 and err == "", err
    printed = tmp / "printed.toml"
    printed.write_text(out)
    assert load_scene(printed) == dataclasses.replace(scene, base_dir=tmp)
    code, out, err = cli(["run", scene_file, "--explain", "--out", tmp / "out"])
    if scene.calibration_only:  # refused by run, so by --explain too: `icfprint calibrate` runs it
        assert code == 2 and out == "" and "icfprint calibrate" in err and not (tmp / "out").exists()
        return
    assert "will run:" in out and not (tmp / "out").exists()
    # a plan the run would refuse (an output the scene cannot give) exits as that run would
    if "refused:" in out:
        assert code == 2 and err.startswith("error: ") and err.count("\n") == 1, err
    else:
        assert code == 0 and err == "", err


@FAST
@given(text=st.one_of(st.text(max_size=200),
                      st.lists(st.sampled_from(["[fold]", "[pattern]", "width_mm = nan", "layers = inf",
                                                "x = 1e300", "[[fold]]", "name = 'a\\nb'", "= 1", "[a.b.c]",
                                                "shape = {kind = 'disk'}", "\ufeff", "\x00", "[fold]\n[fold]"]),
                               max_size=6).map("\n".join)))
def test_loader_on_arbitrary_text_raises_only_scene_error(text, tmp_path):
    path = tmp_path / "garbage.toml"
    path.write_text(text, encoding="utf-8")
    try:
        load_scene(path)
    except SceneError as exc:
        assert str(exc)


@FAST
@given(data=st.binary(max_size=300))
def test_loader_on_arbitrary_bytes_raises_only_scene_error(data, tmp_path):
    path = tmp_path / "bytes.toml"
    path.write_bytes(data)
    try:
        load_scene(path)
    except SceneError as exc:
        assert str(exc)


# ---------------------------------------------------------------------------------------------- bad scenes, run
# (id, scene body (TOML, after name = "small"), needles of which the message must contain one)
LOADER_REJECTS = [
    ("nan-width", '[fold]\nwidth_mm = nan\n', ["fold.width_mm"]),
    ("inf-length", '[fold]\nlength_mm = inf\n', ["fold.length_mm"]),
    ("minus-inf-height", '[fold]\nlayer_height_mm = -inf\n', ["fold.layer_height_mm"]),
    ("huge-width", '[fold]\nwidth_mm = 1e300\n', ["fold.width_mm"]),
    ("zero-layers", '[fold]\nlayers = 0\n', ["fold.layers"]),
    ("huge-int-layers", '[fold]\nlayers = 9223372036854775807\n', ["fold.layers"]),
    ("negative-height", '[pattern]\nkind = "radial"\nlayer_height_mm = -0.1\n', ["pattern.layer_height_mm"]),
    ("nan-lambda", '[material]\nlambda_par = nan\nlambda_perp = 1.2\n', ["material.lambda_par"]),
    ("huge-lambda", '[material]\nlambda_par = 0.5\nlambda_perp = 1e300\n', ["material.lambda_perp"]),
    ("unknown-top-key", 'colour = "red"\n' + SMALL_BODY, ["colour"]),
    ("unknown-table-key", SMALL_BODY + '[slice]\nline_widht_mm = 0.2\n', ["slice.line_widht_mm"]),
    ("string-for-number", '[fold]\nwidth_mm = "6.5"\n', ["fold.width_mm"]),
    ("table-for-number", '[fold]\nwidth_mm = { a = 1 }\n', ["fold.width_mm"]),
    ("list-for-string", '[fold]\ntype = ["S+"]\n', ["fold.type"]),
    ("nested-garbage", '[fold]\ntype = { a = { b = [1, [2, { c = 3 }]] } }\n', ["fold.type"]),
    ("date-for-number", '[slice]\nspacing_mm = 1979-05-27T07:32:00Z\n', ["slice.spacing_mm"]),
    ("table-is-number", 'fold = 3\n', ["fold"]),
    ("array-of-tables", '[[fold]]\ntype = "S+"\n', ["fold"]),
    ("nan-polygon", '[pattern]\nkind = "uniform"\nshape = { kind = "polygon", points_mm = [[0, 0], [nan, 0], [0, 1]] }\n',
     ["pattern.shape.points_mm"]),
    ("two-point-polygon", '[pattern]\nkind = "uniform"\nshape = { kind = "polygon", points_mm = [[0, 0], [1, 0]] }\n',
     ["pattern.shape.points_mm"]),
    ("ragged-points", '[pattern]\nkind = "uniform"\nshape = { kind = "polygon", points_mm = [[0, 0, 0], [1, 0], [0, 1]] }\n',
     ["pattern.shape.points_mm"]),
    ("zero-radius", '[pattern]\nkind = "radial"\nshape = { kind = "disk", radius_mm = 0.0 }\n', ["pattern.shape.radius_mm"]),
    ("nan-radius", '[pattern]\nkind = "radial"\nshape = { kind = "disk", radius_mm = nan }\n', ["pattern.shape.radius_mm"]),
    ("negative-size", '[pattern]\nkind = "uniform"\nshape = { kind = "rect", size_mm = [-3, 1] }\n', ["pattern.shape.size_mm"]),
    ("empty-want", SMALL_BODY.replace('want = ["gcode", "paths"]', "want = []"), ["outputs.want"]),
    ("unknown-output", SMALL_BODY.replace('"paths"', '"stl"'), ["outputs.want"]),
    ("nan-tolerance", '[predict]\ntolerance = nan\n', ["predict.tolerance"]),
    ("zero-spacing", SMALL_BODY + '[slice]\nspacing_mm = 0\n', ["slice.spacing_mm"]),
    ("inf-speed", SMALL_BODY + '[printer]\nprint_speed_mm_s = inf\n', ["printer.print_speed_mm_s"]),
    ("negative-speed", SMALL_BODY + '[printer]\ntravel_speed_mm_s = -1\n', ["printer.travel_speed_mm_s"]),
    ("hot-nozzle", SMALL_BODY + '[printer]\nnozzle_temp_c = 1e300\n', ["printer.nozzle_temp_c"]),
    ("bad-profile", SMALL_BODY + '[printer]\nprofile = "marlin\\n"\n', ["printer.profile"]),
    ("ridge-nan-alpha", '[ridge]\nalpha_deg = [nan, 72]\n', ["ridge.alpha_deg"]),
    ("ridge-huge-radius", '[ridge]\nradius_mm = 1e300\n', ["ridge.radius_mm"]),
    ("grid-without-file", '[pattern]\nkind = "grid"\n', ["pattern.file"]),
    ("grid-missing-file", '[pattern]\nkind = "grid"\nfile = "nope.npz"\n', ["pattern.file"]),
]


@pytest.mark.parametrize("command", ["run", "predict", "slice", "calibrate", "run --explain", "run --print-config"])
@pytest.mark.parametrize("body, needles", [c[1:] for c in LOADER_REJECTS], ids=[c[0] for c in LOADER_REJECTS])
def test_bad_scene_exits_2_and_leaves_earlier_files(command, body, needles, earlier_output, tmp_path):
    """Every command that reads a scene rejects it the same way, before touching --out."""
    out, before = earlier_output
    scene = tmp_path / "bad.toml"
    scene.write_text('name = "small"\n' + body)
    code, stdout, err = cli([*command.split(), scene, "--out", out])
    assert_bad_input(code, err, needles)
    assert stdout == ""
    assert snapshot(out) == before


BAD_NAMES = [("newline", 'name = "a\\nb"\n'), ("slash", 'name = "a/b"\n'), ("dotdot", 'name = ".."\n'),
             ("empty", 'name = ""\n'), ("65-chars", f'name = "{"a" * 65}"\n'), ("long", f'name = "{"b" * 5000}"\n'),
             ("nul", 'name = "a\\u0000b"\n'), ("backslash", 'name = "a\\\\b"\n'), ("number", "name = 3\n")]


@pytest.mark.parametrize("text", [t for _, t in BAD_NAMES], ids=[i for i, _ in BAD_NAMES])
def test_bad_names_are_rejected_before_anything_is_written(text, tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(text + SMALL_BODY)
    code, _, err = cli(["run", scene, "--out", tmp_path / "out"])
    assert_bad_input(code, err, ["name"])
    assert snapshot(tmp_path / "out") == {}


def test_a_hostile_file_name_gives_a_safe_output_name(tmp_path):
    """No `name` key: the file's stem names the outputs, cleaned of newlines and separators."""
    scene = tmp_path / ("we ird\nname;" + "c" * 200 + ".toml")
    scene.write_text(SMALL_BODY)
    code, _, err = cli(["run", scene, "--out", tmp_path / "out"])
    assert code == 0, err
    names = snapshot(tmp_path / "out")
    assert names and all(re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}(_paths\.png|\.\w+)", n) for n in names), names


# Scenes that load but cannot be made: the failure is found by a later stage and must still be bad input.
RUNTIME_REJECTS = [
    ("bed-too-small", SMALL_BODY + '[printer]\nbed_size_mm = [1.0, 1.0]\n', ["printer.bed_size_mm"], None),
    ("origin-off-bed", SMALL_BODY + '[printer]\norigin_mm = [10000.0, 10000.0]\n', ["printer.origin_mm"], None),
    ("ridge-thicker-than-radius", '[ridge]\nradius_mm = 1.0\nthickness_mm = 1000.0\n', ["thickness_mm"], None),
    ("zero-area-polygon",
     '[pattern]\nkind = "uniform"\nshape = { kind = "polygon", points_mm = [[0, 0], [1, 0], [2, 0]] }\n',
     ["pattern.shape"], "a zero-area polygon is reported as 'polygon(points_mm, holes_mm) is not a valid polygon: "
                        "Self-intersection[1 0]' without the key pattern.shape.points_mm (director.polygon's "
                        "ValueError passes through unchanged)"),
    ("self-intersecting-polygon",
     '[pattern]\nkind = "uniform"\nshape = { kind = "polygon", points_mm = [[0, 0], [2, 2], [2, 0], [0, 2]] }\n',
     ["pattern.shape"], "a bow-tie polygon's message does not name pattern.shape.points_mm"),
    ("hole-outside",
     '[pattern]\nkind = "uniform"\nshape = { kind = "polygon", points_mm = [[0, 0], [4, 0], [4, 4], [0, 4]], '
     'holes_mm = [[[10, 10], [11, 10], [11, 11]]] }\n',
     ["pattern.shape"], "a hole outside the outline: message does not name pattern.shape.holes_mm"),
    ("disk-1e-9", '[pattern]\nkind = "radial"\nshape = { kind = "disk", radius_mm = 1e-9 }\n', ["pattern.shape"],
     "disk radius 1e-9: 'shape is smaller than the sampling cell (0.05 mm ...): nothing to slice' names no "
     "pattern.shape key (slicer/grid.py sample_field)"),
    ("smaller-than-a-line", '[pattern]\nkind = "uniform"\nshape = { kind = "rect", size_mm = [0.05, 0.05] }\n',
     ["pattern.shape"], "a 0.05 mm square: 'shape too small to slice: no path of line width 0.2 mm fits' names "
                        "neither pattern.shape nor slice.line_width_mm"),
    ("disk-1e300", '[pattern]\nkind = "radial"\nshape = { kind = "disk", radius_mm = 1e300 }\n', ["pattern.shape"],
     "disk radius 1e300 passes the loader (ShapeConfig has no max); shapely prints a RuntimeWarning "
     "(overflow in buffer) on stderr before the error line, which names no key (was 'Maximum allowed size "
     "exceeded'; with the slicer's grid-size limit 'shape 2e+300 x 2e+300 mm ... needs inf grid cells')"),
    ("polygon-1e300",
     '[pattern]\nkind = "uniform"\nshape = { kind = "polygon", points_mm = [[0, 0], [1e300, 0], [0, 1e300]] }\n',
     ["pattern.shape"], "polygon with 1e300 mm coordinates passes the loader (points_mm unbounded); the "
                        "error names no key ('Maximum allowed size exceeded', or the grid-cell limit)"),
    ("fold-1e-9", '[fold]\nwidth_mm = 1e-9\nlength_mm = 1e-9\n', ["fold.width_mm", "fold.length_mm"],
     "a 1e-9 mm fold: 'shape is smaller than the sampling cell' names no key"),
    ("fold-1000mm", '[fold]\nwidth_mm = 1000\nlength_mm = 1000\n', ["fold."],
     "width_mm = length_mm = 1000 (the loader's maximum) is rejected only by the slicer, without a fold key: "
     "at commit 2e6b2b4 slicer/grid.py allocated a 20000 x 40000 float array (MemoryError, exit 1; OOM kill "
     "without a memory cap); with the grid-cell limit: 'shape 1000 x 2000 mm at spacing_mm / 4 ... needs 8e8 "
     "grid cells', which names spacing_mm but not fold.width_mm / fold.length_mm"),
    ("gcode-of-a-bare-ridge", '[ridge]\nradius_mm = 1.0\n[outputs]\nwant = ["gcode"]\n', ["outputs.want"],
     "a bare [ridge] scene asked for G-code exited 0 with a warning and wrote only the report (fuzz round 12)"),
    ("prediction-of-a-pattern",
     '[pattern]\nkind = "radial"\nshape = { kind = "disk", radius_mm = 2.0 }\n[outputs]\nwant = ["prediction"]\n',
     ["outputs.want"], "a general pattern asked for a fold prediction exited 0 (fuzz round 12)"),
    ("spacing-1e-9", SMALL_BODY + '[slice]\nspacing_mm = 1e-9\n', ["slice.spacing_mm"], None),
    ("line-width-1e-9", SMALL_BODY + '[slice]\nline_width_mm = 1e-9\n', ["slice.line_width_mm"], None),
    ("shape-disk-with-size", '[pattern]\nkind = "radial"\nshape = { kind = "disk", radius_mm = 1.0, size_mm = [1, 2] }\n'
     '[outputs]\nwant = ["gcode"]\n', ["pattern.shape.size_mm"],
     "a disk with size_mm is accepted and size_mm silently ignored, unlike pattern.file or "
     "fold.straight_width_mm, which the loader rejects where they are not used"),
    ("width-range-reversed", SMALL_BODY + '[slice]\nwidth_range = [1.4, 0.6]\n', ["slice.width_range"], None),
    ("line-as-thin-as-the-layer", '[pattern]\nkind = "uniform"\nshape = { kind = "rect", size_mm = [3.0, 1.0] }\n'
     'layer_height_mm = 0.05\n[slice]\nline_width_mm = 0.05\n[printer]\nprofile = "marlin"\n'
     '[outputs]\nwant = ["gcode"]\n', ["slice.line_width_mm", "pattern.layer_height_mm"],
     "line_width_mm = layer_height_mm = 0.05 (marlin): 'line widths must be >= the layer height for the "
     "rounded-rectangle cross-section (min width 0.05 mm, layer height 0.05 mm)' names no key, and 0.05 >= 0.05 "
     "holds as printed"),
    ("first-layer-thicker-than-the-line", '[fold]\nwidth_mm = 2\nlength_mm = 3\nlayers = 1\n[printer]\nprofile = "marlin"\n'
     'first_layer_height_mm = 5\n[outputs]\nwant = ["gcode"]\n', ["printer.first_layer_height_mm = 5 mm"],
     "a 5 mm first layer under 0.2 mm lines (marlin): the message gave the layer height 0.1 mm, which the "
     "widths clear, not the first layer's 5 mm that fails (CLI fuzz)"),
]
PRINTER_HUGE = ["max_z_mm", "print_speed_mm_s", "travel_speed_mm_s", "z_speed_mm_s", "z_hop_mm", "retract_mm",
                "nozzle_diameter_mm", "syringe_diameter_mm", "flow_multiplier", "pulses_per_ul"]
for _key in PRINTER_HUGE:
    RUNTIME_REJECTS.append((f"printer-{_key}-1e300", SMALL_BODY + f'[printer]\n{_key} = 1e300\n', [f"printer.{_key}"],
                            f"printer.{_key} = 1e300 passes the loader (no upper bound in scene._printer) and "
                            "crashes the G-code writer: gcode/fmt.py casts to int64 (RuntimeWarning on stderr), "
                            "IndexError or OverflowError, exit 1"))
RUNTIME_REJECTS.append(("printer-speed-1e-300", SMALL_BODY + '[printer]\nprint_speed_mm_s = 1e-300\n',
                        ["printer.print_speed_mm_s"], "print_speed_mm_s = 1e-300: IndexError in the writer, exit 1"))


def test_a_part_too_tall_names_max_z_first(earlier_output, tmp_path):
    """A part above printer.max_z_mm is blamed on that key (the message led with printer.bed_size_mm,
    fuzz round 12), and the stage's list of keys to check has the ones that set the height."""
    out, before = earlier_output
    scene = tmp_path / "tall.toml"
    scene.write_text('name = "small"\n[pattern]\nkind = "uniform"\nshape = { kind = "rect", size_mm = [3.0, 2.0] }\n'
                     'layers = 3\nlayer_height_mm = 0.5\n[printer]\nmax_z_mm = 1.0\n[outputs]\nwant = ["gcode"]\n')
    code, _, err = cli(["run", scene, "--out", out])
    assert_bad_input(code, err)
    assert err.startswith("error: printer.max_z_mm: "), err
    assert all(k in err for k in ("pattern.layers", "printer.first_layer_height_mm")), err
    assert snapshot(out) == before


@pytest.mark.parametrize(
    "body, needles",
    [pytest.param(b, n, id=i) for i, b, n, _bug in RUNTIME_REJECTS])  # every bug recorded here is fixed
def test_scene_that_cannot_be_made_exits_2_and_leaves_earlier_files(body, needles, earlier_output, tmp_path):
    out, before = earlier_output
    scene = tmp_path / "bad.toml"
    scene.write_text('name = "small"\n' + body)
    code, _, err = cli(["run", scene, "--out", out])
    assert_bad_input(code, err, needles)
    assert snapshot(out) == before


@SLOWER
@given(key=st.sampled_from(["line_width_mm", "spacing_mm", "min_path_mm"]),
       value=st.one_of(st.floats(min_value=0.02, max_value=0.4), st.sampled_from([0.0, -1.0, 1e3, 1e300, 11.0])))
def test_slice_values_either_work_or_are_bad_input(key, value, tmp_path_factory):
    """Any slice setting in (or just out of) range: a valid run with finite JSON, or exit 2 naming a key.

    Widths stay below the 1 mm width of the rectangle: a line wider than the shape is the known bug of the
    'smaller-than-a-line' case above, and tiny widths the 'spacing-1e-9' one.
    """
    tmp = tmp_path_factory.mktemp("slice")
    scene = tmp / "s.toml"
    scene.write_text(SMALL + f"[slice]\n{key} = {value!r}\n")
    code, out, err = cli(["run", scene, "--out", tmp / "out", "--json"])
    if code == 0:
        report = strict_json(out)
        assert report["name"] == "small" and (tmp / "out" / "small.gcode").stat().st_size > 0
        code, out, err = cli(["check", tmp / "out" / "small.gcode"])
        assert code == 0, f"slice.{key} = {value!r}: the written G-code fails `icfprint check`: {out}"
    else:
        assert_bad_input(code, err, [f"slice.{key}", "slice.", "printer.", "pattern.shape"])
        assert snapshot(tmp / "out") == {}


@SLOWER
@given(lambdas=st.tuples(st.sampled_from([1e-3, 0.5, 0.9]), st.sampled_from([1.33, 2.4, 100.0])),
       thick=st.one_of(st.none(), st.sampled_from([1e-3, 1.0, 100.0])),
       fold_type=st.sampled_from(["S+", "S-", "A+", "A-"]),
       width=st.sampled_from([1e-9, 1e-3, 6.5, 1000.0]), length=st.sampled_from([1e-9, 16.0, 1000.0]),
       layers=st.sampled_from([1, 1000]), height=st.sampled_from([1e-9, 0.1, 10.0]),
       hinge=st.sampled_from(["free", "sprung", "metric"]), flank=st.sampled_from(["wunderlich", "narrow"]),
       stiffness=st.sampled_from([0.0, 1e9]), angle=st.sampled_from([0.0, 360.0]),
       ridge=st.sampled_from(["none", "analytic", "thin", "fe", "auto"]), tolerance=st.sampled_from([1e-4, 0.1]))
def test_extreme_fold_predictions_are_finite_or_bad_input(lambdas, thick, fold_type, width, length, layers, height,
                                                          hinge, flank, stiffness, angle, ridge, tolerance,
                                                          tmp_path_factory):
    """Every accepted fold at the edges of the loader's ranges: a finite report (strict JSON) or exit 2.

    lambda_par < lambda_perp here: equal stretches with a ridge wanted are the known bug tested below; so is a
    tolerance under the models' own minimum (fe: 1e-7).
    """
    material = {"lambda_par": lambdas[0], "lambda_perp": lambdas[1]}
    if thick is not None:
        material["lambda_thick"] = thick
    doc = {"name": "fold", "material": material,
           "fold": {"type": fold_type, "width_mm": width, "length_mm": length, "layers": layers,
                    "layer_height_mm": height},
           "predict": {"hinge": hinge, "flank": flank, "hinge_stiffness": stiffness, "hinge_angle_deg": angle,
                       "ridge": ridge, "tolerance": tolerance},
           "outputs": {"want": ["prediction", "ridge"]}}
    tmp = tmp_path_factory.mktemp("fold")
    scene = tmp / "fold.toml"
    scene.write_text(tomli_w.dumps(doc))
    code, out, err = cli(["run", scene, "--out", tmp / "out", "--json"], seconds=60)
    if code == 0:
        assert strict_json(out)["prediction"]["kappa"] >= 0
        assert strict_json((tmp / "out" / "fold.json").read_text()) == strict_json(out)
    else:
        # A refused fold must name a scene key (the internal "thickness_mm" and "a report value is not
        # finite" wordings, once accepted here, are fixed: test_fold_thicker_than_its_ridge_radius_names_a_
        # fold_key, test_non_finite_ridge_result_names_the_value_and_the_keys).
        assert_bad_input(code, err, ["fold.", "material.", "predict."])
        assert snapshot(tmp / "out") == {}


def test_tolerance_the_loader_accepts_is_accepted_by_the_ridge_model(tmp_path):
    scene = tmp_path / "tol.toml"
    scene.write_text('[predict]\nridge = "analytic"\ntolerance = 1e-12\n[outputs]\nwant = ["prediction", "ridge"]\n')
    code, _, err = cli(["run", scene, "--out", tmp_path / "out"])
    assert code == 0 or "predict.tolerance" in err, err


def test_non_finite_ridge_result_names_the_value_and_the_keys(tmp_path):
    scene = tmp_path / "inf.toml"
    scene.write_text('[material]\nlambda_par = 0.001\nlambda_perp = 1.33\nlambda_thick = 0.001\n'
                     '[fold]\nwidth_mm = 0.001\nlength_mm = 1e-9\nlayers = 1\nlayer_height_mm = 1e-9\n'
                     '[predict]\nhinge = "free"\nridge = "fe"\n[outputs]\nwant = ["prediction", "ridge"]\n')
    code, _, err = cli(["run", scene, "--out", tmp_path / "out"])
    assert_bad_input(code, err, ["fold.", "material."])


def test_shell_on_a_too_thick_fold_names_a_fold_key(tmp_path):
    scene = tmp_path / "thick.toml"
    scene.write_text('[predict]\nhinge = "shell"\n[fold]\nlayers = 1000\nlayer_height_mm = 10\n'
                     '[outputs]\nwant = ["prediction"]\n')
    code, _, err = cli(["run", scene, "--out", tmp_path / "out"])
    assert_bad_input(code, err, ["fold."])


def test_fold_thicker_than_its_ridge_radius_names_a_fold_key(tmp_path):
    scene = tmp_path / "thick.toml"
    scene.write_text('[fold]\nwidth_mm = 1e-9\nlength_mm = 1e-9\nlayers = 1\nlayer_height_mm = 1e-9\n'
                     '[predict]\nridge = "analytic"\n[outputs]\nwant = ["prediction", "ridge"]\n')
    code, _, err = cli(["run", scene, "--out", tmp_path / "out"])
    assert_bad_input(code, err, ["fold."])


def test_equal_stretches_with_a_ridge_wanted(tmp_path):
    scene = tmp_path / "flat.toml"
    scene.write_text('[material]\nlambda_par = 0.8\nlambda_perp = 0.8\n[predict]\nridge = "analytic"\n'
                     '[outputs]\nwant = ["prediction", "ridge"]\n')
    code, out, err = cli(["run", scene, "--out", tmp_path / "out", "--json"])
    assert code == 0 and strict_json(out)["prediction"]["kappa"] == 0, err
    assert "no ridge to relax: the sheet stays flat (kappa = 0)" in strict_json(out)["warnings"]


# ---------------------------------------------------------------------------------------------- grid files
def _npz(path: Path, **arrays) -> Path:
    np.savez(path, **arrays)
    return path


THETA, MASK = np.zeros((20, 10)), np.ones((20, 10), dtype=bool)
NPZ_CASES = {
    "nan-theta": (dict(theta=THETA * np.nan, mask=MASK, pixel_mm=0.1, origin_mm=[0.0, 0.0]), None),
    "empty-mask": (dict(theta=THETA, mask=~MASK, pixel_mm=0.1, origin_mm=[0.0, 0.0]), None),
    "wrong-keys": (dict(angle=THETA, mask=MASK), None),
    "zero-pixel": (dict(theta=THETA, mask=MASK, pixel_mm=0.0, origin_mm=[0.0, 0.0]), None),
    "nan-origin": (dict(theta=THETA, mask=MASK, pixel_mm=0.1, origin_mm=[np.nan, 0.0]), None),
    "1d-theta": (dict(theta=np.zeros(5), mask=np.ones(5, bool), pixel_mm=0.1, origin_mm=[0.0, 0.0]), None),
    "shape-mismatch": (dict(theta=THETA, mask=MASK[:5], pixel_mm=0.1, origin_mm=[0.0, 0.0]), None),
    "mask-of-2": (dict(theta=THETA, mask=MASK * 2, pixel_mm=0.1, origin_mm=[0.0, 0.0]), None),
    "object-array": (dict(theta=np.array([None] * 200, dtype=object).reshape(20, 10), mask=MASK, pixel_mm=0.1,
                          origin_mm=[0.0, 0.0]),
                     "an object array in the .npz: 'Object arrays cannot be loaded when allow_pickle=False' names "
                     "neither the file nor pattern.file (director.load_npz reads data['theta'] outside its try)"),
    "huge-pixel": (dict(theta=THETA, mask=MASK, pixel_mm=1e300, origin_mm=[0.0, 0.0]),
                   "pixel_mm = 1e300: shapely RuntimeWarnings on stderr before the error line"),
    "tiny-pixel": (dict(theta=THETA, mask=MASK, pixel_mm=1e-9, origin_mm=[0.0, 0.0]),
                   "pixel_mm = 1e-9: 'shape too small to slice' names neither the file nor pattern.file"),
    # CLI fuzz (helper, this pass)
    "complex-theta": (dict(theta=THETA.astype(complex), mask=MASK, pixel_mm=0.1, origin_mm=[0.0, 0.0]),
                      "a complex theta sliced with a ComplexWarning on stderr, its imaginary part dropped"),
    "huge-theta": (dict(theta=np.full_like(THETA, 1e308), mask=MASK, pixel_mm=0.1, origin_mm=[0.0, 0.0]),
                   "theta = 1e308: overflow RuntimeWarnings on stderr, then 'must have finite theta'"),
    "bool-pixel": (dict(theta=THETA, mask=MASK, pixel_mm=np.array(True), origin_mm=[0.0, 0.0]),
                   "pixel_mm = True was read as 1 mm (exit 0)"),
    "text-pixel": (dict(theta=THETA, mask=MASK, pixel_mm=np.array("0.1"), origin_mm=[0.0, 0.0]),
                   "pixel_mm = '0.1' (text) was read as 0.1 mm (exit 0)"),
}


def _grid_scene(tmp: Path, file: Path) -> Path:
    scene = tmp / "grid.toml"
    scene.write_text(f'name = "small"\n[pattern]\nkind = "grid"\nfile = "{file}"\n[outputs]\nwant = ["gcode", "paths"]\n')
    return scene


@pytest.mark.parametrize("arrays", [pytest.param(a, marks=[xfail(r)] if r and k in STILL_OPEN else [], id=k)
                                    for k, (a, r) in NPZ_CASES.items()])
def test_bad_npz_grid_is_bad_input(arrays, earlier_output, tmp_path):
    out, before = earlier_output
    file = _npz(tmp_path / "pattern.npz", **arrays)
    code, _, err = cli(["slice", _grid_scene(tmp_path, file), "--out", out])
    assert_bad_input(code, err, [str(file), "pattern.file"])
    # a pattern's geometry does not read the material: its keys are not offered as the cause (fuzz 11)
    assert "material." not in err
    assert snapshot(out) == before


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04" + b"garbage" * 20, b"hello", bytes(range(256))],
                         ids=["empty", "corrupt-zip", "text", "binary"])
def test_corrupt_npz_is_bad_input(content, tmp_path):
    file = tmp_path / "pattern.npz"
    file.write_bytes(content)
    code, _, err = cli(["slice", _grid_scene(tmp_path, file), "--out", tmp_path / "out"])
    assert_bad_input(code, err, [str(file), "pattern.file"])
    assert snapshot(tmp_path / "out") == {}
    # a file that is no zip at all is said to be no .npz, not "pickled data" (fuzz round 12)
    assert "pickle" not in err


def _rewrite(name: str, change):
    def apply(folder: Path):
        path = folder / name
        path.write_text(change(path.read_text()))
    return apply


def _remove(name: str):
    return lambda folder: (folder / name).unlink()


def _replace_bytes(name: str, data: bytes):
    return lambda folder: (folder / name).write_bytes(data)


def _ragged(text: str) -> str:
    lines = text.splitlines()
    lines[3] += ",0.5"
    return "\n".join(lines) + "\n"


VECTOR_SLICER_CASES = {
    "missing-theta": (_remove("theta_field.csv"), None),
    "missing-shape": (_remove("shape.csv"), None),
    "missing-config": (_remove("config.txt"), None),
    "ragged-theta": (_rewrite("theta_field.csv", _ragged), None),
    "ragged-shape": (_rewrite("shape.csv", _ragged), None),
    "empty-shape": (_replace_bytes("shape.csv", b""), None),
    "letters-in-theta": (_replace_bytes("theta_field.csv", b"a,b,c\n"), None),
    "nan-theta": (_rewrite("theta_field.csv", lambda t: t.replace("0.00000000", "nan")), None),
    "empty-mask": (_rewrite("shape.csv", lambda t: t.replace("1", "0")), None),
    "mask-of-2": (_rewrite("shape.csv", lambda t: t.replace("1", "2")), None),
    "nan-print-radius": (_replace_bytes("config.txt", b"PrintRadius nan\n"), None),
    "no-print-radius": (_replace_bytes("config.txt", b"SeedSpacing 5\n"), None),
    "tiny-print-radius": (_replace_bytes("config.txt", b"PrintRadius 1e-300\n"),
                          "config.txt PrintRadius 1e-300: 'Maximum allowed size exceeded' names neither the "
                          "folder nor pattern.file"),
    "latin1-config": (_replace_bytes("config.txt", "PrintRadius 2.5 # \u00b5m\n".encode("latin-1")),
                      "a Latin-1 config.txt: the decode error named no file (CLI fuzz)"),
    "huge-theta": (_rewrite("theta_field.csv", lambda t: t.replace("0.00000000", "1e308")),
                   "theta 1e308 in the CSV: overflow RuntimeWarnings on stderr (CLI fuzz)"),
    "binary-shape": (_replace_bytes("shape.csv", bytes(range(256))),
                     "a binary shape.csv: \"'utf-8' codec can't decode byte 0x80\" names no file "
                     "(director._read_csv_matrix lets UnicodeDecodeError through)"),
}


@pytest.mark.parametrize("mutate", [pytest.param(m, marks=[xfail(r)] if r and k in STILL_OPEN else [], id=k)
                                    for k, (m, r) in VECTOR_SLICER_CASES.items()])
def test_bad_vector_slicer_folder_is_bad_input(mutate, earlier_output, tmp_path):
    out, before = earlier_output
    folder = tmp_path / "vs_pattern"
    shutil.copytree(VECTOR_SLICER_FOLDER, folder)
    mutate(folder)
    code, _, err = cli(["slice", _grid_scene(tmp_path, folder), "--out", out])
    assert_bad_input(code, err, [str(folder), "pattern.file"])
    assert snapshot(out) == before


# ---------------------------------------------------------------------------------------------- --out and paths
@pytest.fixture
def small_scene(tmp_path) -> Path:
    scene = tmp_path / "small.toml"
    scene.write_text(SMALL)
    return scene


def test_out_under_a_file_and_out_that_is_a_file(small_scene, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_bytes(b"keep me")
    for out in (blocker / "sub", blocker / "sub" / "deeper", blocker):
        code, _, err = cli(["run", small_scene, "--out", out])
        assert_bad_input(code, err, ["--out"])
    assert blocker.read_bytes() == b"keep me"


@pytest.mark.parametrize("command", ["predict", "slice", "calibrate"])
def test_every_scene_command_rejects_an_out_under_a_file(command, small_scene, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_bytes(b"")
    code, _, err = cli([command, small_scene, "--out", blocker / "sub"])
    assert_bad_input(code, err, ["--out"])


def test_read_only_out_folder(small_scene, tmp_path):
    if os.geteuid() == 0:
        pytest.skip("running as root: a read-only folder is writable for root, so this case cannot be made")
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        code, _, err = cli(["run", small_scene, "--out", folder])
        assert_bad_input(code, err, ["--out"])
        assert snapshot(folder) == {}
    finally:
        folder.chmod(0o755)


@pytest.mark.parametrize("out, reason", [
    pytest.param("x" * 300, None, id="name-too-long"),
    pytest.param("a\x00b", None, id="nul"),
    pytest.param("", None,
        id="empty"),
])
def test_unusable_out_argument(out, reason, small_scene, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    before = snapshot(tmp_path)
    code, _, err = cli(["run", small_scene, "--out", out if out in ("", "a\x00b") else tmp_path / out])
    assert_bad_input(code, err, ["--out"])
    assert snapshot(tmp_path) == before


def test_output_name_taken_by_a_folder_changes_nothing(earlier_output, small_scene):
    out, _ = earlier_output
    (out / "small_paths.png").unlink()
    (out / "small_paths.png").mkdir()
    before = snapshot(out)
    code, _, err = cli(["run", small_scene, "--out", out])
    assert_bad_input(code, err, ["small_paths.png"])
    assert snapshot(out) == before


@pytest.mark.parametrize("scene, needles", [
    ("missing.toml", ["missing.toml"]),
    (".", ["."]),
    pytest.param("a\x00b.toml", ["a\x00b", "SCENE", "scene"],
        id="nul"),
    pytest.param("y" * 300 + ".toml", ["y" * 50], id="name-too-long"),
])
def test_unusable_scene_argument(scene, needles, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for command in ("run", "predict", "slice", "calibrate"):
        code, _, err = cli([command, scene, "--out", tmp_path / "out"])
        assert_bad_input(code, err, needles)
    assert snapshot(tmp_path / "out") == {}


@pytest.mark.parametrize("command", [
    pytest.param(["run", "/dev/zero"], id="scene"),
    pytest.param(["check", "/dev/zero"], id="gcode"),
])
def test_endless_input_file_is_bad_input(command, tmp_path):
    code, _, err = cli([*command, "--out", tmp_path / "out"] if command[0] == "run" else command,
                       seconds=30, extra_bytes=1 << 30)
    assert_bad_input(code, err, ["/dev/zero"])


# (a UTF-8 byte-order mark is read past: tests/test_scene.py)
@pytest.mark.parametrize("content", [b"\x00\x01\x02\xff", "name = 'é'".encode("latin-1"), b"[fold\n"],
                         ids=["binary", "latin-1", "unclosed-table"])
def test_unreadable_scene_file(content, tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_bytes(content)
    code, _, err = cli(["run", scene, "--out", tmp_path / "out"])
    assert_bad_input(code, err, [str(scene)])


@pytest.mark.parametrize("existed", [True, False], ids=["earlier-files", "no-earlier-files"])
def test_a_rename_that_fails_part_way_leaves_the_earlier_files(existed, tmp_path, monkeypatch):
    """CLI fuzz: with the report made immutable (chattr +i), a run renamed the G-code and the picture into
    place, then failed on the report: new G-code beside an old report. The renames already done are now
    undone (the earlier files kept as hidden links until the last rename), and the error names the file.
    The failure is injected at the third rename, so the test runs without root."""
    from icfprint import output

    out = tmp_path / "out"
    out.mkdir()
    names = ["a.gcode", "a_paths.png", "a.json"]
    if existed:
        for name in names:
            (out / name).write_text("OLD " + name)
    before = snapshot(out)
    real_replace = os.replace

    def replace(src, dst):
        if Path(dst).name == "a.json" and Path(src).name.endswith(".tmp"):
            raise PermissionError(1, "Operation not permitted")
        return real_replace(src, dst)

    monkeypatch.setattr(output.os, "replace", replace)
    with pytest.raises(output.OutputError, match="cannot write .*a.json: Operation not permitted"):
        output.write_files(out, {name: "NEW " + name for name in names})
    assert snapshot(out) == before  # hidden temporary and kept files included


def _three_old_files(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    names = ["a.gcode", "a_paths.png", "a.json"]
    for name in names:
        (out / name).write_text("OLD " + name)
    return out, names


def test_a_rename_that_cannot_be_undone_says_so_and_keeps_the_earlier_content(tmp_path, monkeypatch):
    """Review: when putting an earlier file back failed too, its kept copy was deleted (the only copy)
    and the error still said the earlier files were kept. The copy now stays, and the error names it."""
    from icfprint import output

    out, names = _three_old_files(tmp_path)
    real_replace = os.replace

    def replace(src, dst):
        if Path(dst).name == "a.json" or (Path(dst).name == "a.gcode" and Path(src).name.endswith(".old")):
            raise PermissionError(1, "Operation not permitted")
        return real_replace(src, dst)

    monkeypatch.setattr(output.os, "replace", replace)
    with pytest.raises(output.OutputError, match="already replaced and not restored: .*a.gcode \\(earlier content: ") as err:
        output.write_files(out, {name: "NEW " + name for name in names})
    kept = Path(str(err.value).split("earlier content: ")[1].rstrip(")"))
    assert kept.read_text() == "OLD a.gcode" and (out / "a_paths.png").read_text() == "OLD a_paths.png"


def test_keeping_an_earlier_file_that_fails_part_way_leaves_nothing(tmp_path, monkeypatch):
    """Review: where hard links fail the earlier file is copied; a copy that failed part-way (a full
    disk) left a hidden partial file. Now it is removed, the file is replaced without a way back (as
    before rollback existed), and a file this user may not read no longer blocks the run."""
    from icfprint import output

    out, names = _three_old_files(tmp_path)

    def no_link(src, dst):
        raise PermissionError(1, "Operation not permitted")

    def half_copy(src, dst):
        Path(dst).write_text("OL")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(output.os, "link", no_link)
    monkeypatch.setattr(output.shutil, "copy2", half_copy)
    output.write_files(out, {name: "NEW " + name for name in names})
    assert snapshot(out) == {name: hashlib.sha256(f"NEW {name}".encode()).hexdigest() for name in names}


# ---------------------------------------------------------------------------------------------- arguments
@pytest.mark.parametrize("argv, needles", [
    (["run", "--only", "gcode,../x"], ["--only"]),
    (["run", "--only", ","], ["--only"]),
    (["run", "--only", "gcode\nmesh"], ["--only"]),
    (["run", "--frobnicate"], ["--frobnicate"]),
    (["predict", "--explain", "x.toml"], ["--explain"]),
    (["check"], ["FILE"]),
    (["check", "a.gcode", "--printer", "prusa"], ["--printer"]),
    (["bench", "--quick", "extra"], ["extra"]),
    (["bench", "--slow"], ["--slow"]),
    (["calibrate", "--speeds", "nan"], ["--speeds"]),
    (["calibrate", "--speeds", "inf"], ["--speeds"]),
    (["calibrate", "--speeds", "1e300"], ["--speeds"]),
    (["calibrate", "--spacings", "-0.2"], ["--spacings"]),
    (["calibrate", "--spacings", "0"], ["--spacings"]),
    (["calibrate", "--priming", "-1"], ["--priming"]),
    (["calibrate", "--priming", "1,,x"], ["--priming"]),
    (["calibrate", "--printer", "hyrel-30m\n"], ["--printer"]),
    (["calibrate", "--speeds", ",".join(["1"] * 400)], ["speeds"]),
    ([], ["{run,predict,slice,calibrate,check,bench}"]),
    (["--frob"], ["--frob", "{run,predict,slice,calibrate,check,bench}"]),
])
def test_bad_arguments(argv, needles, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = cli(argv + (["--out", "out"] if argv[:1] == ["calibrate"] else []))
    assert_bad_input(code, err, needles)
    assert snapshot(tmp_path / "out") == {} and snapshot(tmp_path / "gcode_out") == {}


def test_calibrate_tiny_spacing_is_bad_input(tmp_path):
    code, _, err = cli(["calibrate", "--spacings", "1e-9", "--out", tmp_path / "out"])
    assert_bad_input(code, err, ["--spacings"])


@pytest.mark.parametrize("profile", ["hyrel-30m", "marlin"])
@pytest.mark.parametrize("how", ["run", "calibrate"])
def test_tiny_speed_never_writes_gcode_that_check_rejects(how, profile, tmp_path):
    if how == "run":
        scene = tmp_path / "slow.toml"
        scene.write_text(SMALL + f'[printer]\nprofile = "{profile}"\nprint_speed_mm_s = 1e-6\n')
        code, _, err = cli(["run", scene, "--out", tmp_path / "out"])
        gcode = tmp_path / "out" / "small.gcode"
    else:
        code, _, err = cli(["calibrate", "--speeds", "1e-6", "--printer", profile, "--out", tmp_path / "out"])
        gcode = tmp_path / "out" / "calibration.gcode"
    if code == 2:
        assert_bad_input(code, err, ["speed"])
        return
    assert code == 0, err
    code, out, _ = cli(["check", gcode])
    assert code == 0, out


def test_calibration_scene_tiny_spacing_is_bad_input(tmp_path):
    scene = tmp_path / "cal.toml"
    scene.write_text("[calibration]\nspacings_mm = [1e-300]\n")
    code, _, err = cli(["calibrate", scene, "--out", tmp_path / "out"])
    assert_bad_input(code, err, ["calibration.spacings_mm"])


@SLOWER
@given(flag=st.sampled_from(["--speeds", "--spacings", "--priming"]),
       text=st.text(alphabet="0123456789.,-+eEnaifx ", min_size=1, max_size=10))
def test_calibrate_flag_text_is_a_grid_or_bad_input(flag, text, tmp_path_factory):
    try:
        numbers = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        numbers = []
    # the known tiny-spacing bug has its own xfail test above
    assume(not (flag == "--spacings" and any(0 < v < 0.01 for v in numbers)))
    # and so has the F0 bug of speeds too small for the G-code's feed resolution
    assume(not (flag == "--speeds" and any(0 < v < 0.01 for v in numbers)))
    tmp = tmp_path_factory.mktemp("cal")
    code, _, err = cli(["calibrate", flag, text, "--out", tmp / "out"])
    if code == 0:
        gcode = tmp / "out" / "calibration.gcode"
        assert gcode.stat().st_size > 0
        code, out, err = cli(["check", gcode])
        assert code == 0, f"calibrate {flag} {text!r} wrote G-code that `icfprint check` rejects: {out}"
    else:
        # a flag's value may be named by its scene key (spacings_mm for --spacings), as cross-checks do
        assert_bad_input(code, err, [flag, "calibration", "printer.bed_size_mm", "speeds_mm_s", "spacings_mm",
                                     "priming_s"])
        assert snapshot(tmp / "out") == {}


# ---------------------------------------------------------------------------------------------- check
def _check(tmp: Path, data: bytes, *extra) -> tuple[int, str, str]:
    path = tmp / "file.gcode"
    path.write_bytes(data)
    return cli(["check", path, *extra])


HEADER = b"; dialect: marlin\nG90\nM83\nG28\n"


@pytest.mark.parametrize("data, finding", [
    (b"G1 X1e300 Y1e300 E1e300 F1e300\n", "X1e300"),
    (HEADER + b"G1 X1e300 Y5 F100\n", "X1e300"),
    (HEADER + b"G1 Xnan Ynan Enan Fnan\n", "nan"),
    (HEADER + b"G1 Xinf Y-inf E1 F100\n", "inf"),
    (HEADER + b"G1 X" + b"9" * 100_000 + b" F100\n", "line 5"),
    (HEADER + b"G1 X1\x00 Y2 F100\n", "NUL"),
    (HEADER + b"; comment \x07 bell\n", "line 5"),
], ids=["huge-no-header", "huge", "nan-words", "inf-words", "100k-digit-number", "nul", "bell"])
def test_check_reports_bad_gcode_as_findings(data, finding, tmp_path):
    """Bad G-code is not bad *input* to `check`: findings on stdout, exit 2, stderr empty."""
    code, out, err = _check(tmp_path, data)
    assert code == 2 and err == "" and "FAILED" in out and finding in out, (code, out, err)
    code, out, err = _check(tmp_path, data, "--json")
    assert code == 2 and strict_json(out)["ok"] is False


@pytest.mark.parametrize("data", [bytes(range(256)) * 4, "; café\n".encode("latin-1"), b"\xff\xfe\x00G"],
                         ids=["binary", "latin-1", "utf16-bom"])
def test_check_unreadable_file_is_bad_input(data, tmp_path):
    code, out, err = _check(tmp_path, data)
    assert_bad_input(code, err, [str(tmp_path / "file.gcode")])
    assert out == ""


def test_check_a_folder_is_bad_input(tmp_path):
    code, _, err = cli(["check", tmp_path])
    assert_bad_input(code, err, [str(tmp_path)])


def test_check_empty_file_is_a_finding(tmp_path):
    code, out, _ = _check(tmp_path, b"")
    assert code == 2 and "FAILED" in out


def test_check_flags_a_carriage_return_in_a_comment(tmp_path):
    code, out, _ = _check(tmp_path, HEADER + b"; note \rG1 X5 Y5 F100\n")
    assert code == 2 and "carriage return" in out


@FAST
@given(data=st.one_of(
    st.binary(max_size=400),
    st.lists(st.one_of(
        st.sampled_from(["G90", "G91", "G21", "G28", "M83", "M82", "G92 E0", "; dialect: marlin",
                         "; dialect: hyrel-30m", "M109 S80", "M6 T0 O1 X0 Y0 Z0", "M221 T0 W0.2 Z0.1 S1 P1000",
                         "M722 T0 S1000 E500 P500", "T0", "N1 G1 X1*12", "(paren comment)", ";\r", "\x1b[2J"]),
        st.builds(lambda g, ax, v: f"{g} {ax}{v}", st.sampled_from(["G0", "G1", "G2", "M104", "G4"]),
                  st.sampled_from(list("XYZEFSPT")),
                  st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(), st.text(max_size=4)))),
        max_size=12).map(lambda lines: "\n".join(lines).encode("utf-8", "surrogatepass"))))
def test_check_never_fails_internally(data, tmp_path_factory):
    """Any bytes: exit 0 (ok) or 2 (findings, or an unreadable file named on one stderr line); never 1."""
    code, out, err = _check(tmp_path_factory.mktemp("chk"), data)
    assert code in (0, 2) and "Traceback" not in err and "internal failure" not in err, (code, err)
    if err:
        assert_bad_input(code, err)
    else:
        assert out.strip()


# ---------------------------------------------------------------------------------------------- determinism
def test_same_scene_twice_gives_byte_identical_files(tmp_path):
    """G-code (and meshes, previews) are byte-identical between runs; the report differs only in timings."""
    first, second = tmp_path / "a", tmp_path / "b"
    for out in (first, second):
        code, _, err = cli(["run", "--out", out], seconds=120)
        assert code == 0, err
    a, b = snapshot(first), snapshot(second)
    gcode = [n for n in a if n.endswith(".gcode")]
    assert gcode and all(a[n] == b[n] for n in gcode)
    assert {n for n in a if a[n] != b[n]} <= {n for n in a if n.endswith(".json")}

    def without_timings(value):
        if isinstance(value, dict):
            return {k: without_timings(v) for k, v in value.items() if k not in ("timings_s", "wall_s")}
        if isinstance(value, list):
            return [without_timings(v) for v in value]
        return value

    for name in (n for n in a if n.endswith(".json")):
        reports = [strict_json((folder / name).read_text()) for folder in (first, second)]
        assert without_timings(reports[0]) == without_timings(reports[1])


def test_failed_run_after_a_good_one_in_the_same_folder(earlier_output, tmp_path):
    """A scene with the same name that fails late (in the G-code planner) leaves the good files as they were."""
    out, before = earlier_output
    scene = tmp_path / "late.toml"
    scene.write_text(SMALL + '[printer]\nbed_size_mm = [1.0, 1.0]\n')
    code, _, err = cli(["run", scene, "--out", out])
    assert_bad_input(code, err, ["printer.bed_size_mm"])
    assert snapshot(out) == before


def test_write_files_writes_long_text_whole_in_slices(tmp_path, monkeypatch):
    """write_files encodes a text a slice at a time (a 0.66 GB G-code text encoded whole needed a second
    0.66 GB): with slices of 3 characters, multi-byte characters among them, the file holds the text's
    UTF-8 bytes exactly, and bytes are written as given."""
    from icfprint import output

    monkeypatch.setattr(output, "ENCODE_CHUNK_CHARS", 3)
    text = "G1 X1 ; é ü — 漢字\n" * 7 + "end"
    written = output.write_files(tmp_path, {"a.gcode": text, "b.bin": b"\x00\xff raw"})
    assert written[0].read_bytes() == text.encode("utf-8")
    assert written[1].read_bytes() == b"\x00\xff raw"


def test_a_part_too_large_for_the_quality_raster_is_refused_before_its_slice(tmp_path):
    """The report's quality raster (pixels of line_width_mm / 9) holds at most quality.MAX_PIXELS: a 200 mm
    square at 0.2 mm lines was refused only after its 75 s slice, at 2.4 GB (scale audit). Now before it
    (the run's time limit, 40 s, is under the slice's), with nothing written, naming slice.line_width_mm;
    and the remedies it names are the least that pass: the line width it gives fits and a micrometre
    less does not, the square it gives fits and a millimetre more does not."""
    import shapely

    from icfprint.slicer import SliceSettings
    from icfprint.stages import check_raster_fits

    scene = tmp_path / "big.toml"
    scene.write_text('name = "big"\n[pattern]\nkind = "radial"\ncentre_mm = [100, 100]\n'
                     'shape = { kind = "rect", size_mm = [200, 200] }\n[slice]\nline_width_mm = 0.2\n')
    out = tmp_path / "out"
    code, _, err = cli(["run", scene, "--out", out, "--only", "paths"])
    assert_bad_input(code, err, ["slice.line_width_mm"])
    assert snapshot(out) == {}
    width = float(re.search(r"slice\.line_width_mm >= ([0-9.]+) mm", err).group(1))
    side = float(re.search(r"within ([0-9.]+) x", err).group(1))
    square = shapely.box(0.0, 0.0, 200.0, 200.0)
    check_raster_fits(square, SliceSettings(line_width_mm=width, spacing_mm=width))
    with pytest.raises(ValueError, match="quality raster"):
        check_raster_fits(square, SliceSettings(line_width_mm=width - 0.001, spacing_mm=width))
    check_raster_fits(shapely.box(0.0, 0.0, side, side), SliceSettings())
    with pytest.raises(ValueError, match="quality raster"):
        check_raster_fits(shapely.box(0.0, 0.0, side + 1.0, side + 1.0), SliceSettings())


def test_the_line_width_the_raster_message_names_fits_the_paths_it_slices(monkeypatch):
    """The pre-slice raster check counts the path ends moved past the edge (``end_overshoot``): at the line
    width its message names, the sliced paths' own raster fits too (review: a 172.3 mm square at the
    width named, 0.201 mm, passed the check and failed in the raster after its slice). With the limit
    lowered to 3e4 pixels, a 4 mm square of oblique lines (every end moved past the edge) is refused at
    0.2 mm lines, and at the named width both the check and the report's raster pass."""
    import shapely

    from icfprint import director as D
    from icfprint.slicer import SliceSettings, layer_metrics, slice_field
    from icfprint.slicer import quality
    from icfprint.stages import check_raster_fits

    monkeypatch.setattr(quality, "MAX_PIXELS", 3.0e4)
    field = D.uniform(shape=D.rect(size_mm=(4.0, 4.0)), angle_rad=math.radians(35.0))
    with pytest.raises(ValueError, match="quality raster") as refused:
        check_raster_fits(field.shape, SliceSettings())
    width = float(re.search(r"slice\.line_width_mm >= ([0-9.]+) mm", str(refused.value)).group(1))
    for overshoot in (0.5, 1.0):
        settings = SliceSettings(line_width_mm=width, spacing_mm=width, min_path_mm=0.5, end_overshoot=overshoot)
        if overshoot == 1.0:  # the farther ends need a wider line: the check says so before the slice
            try:
                check_raster_fits(field.shape, settings)
            except ValueError as exc:
                width = float(re.search(r"slice\.line_width_mm >= ([0-9.]+) mm", str(exc)).group(1))
                settings = SliceSettings(line_width_mm=width, spacing_mm=width, min_path_mm=0.5, end_overshoot=1.0)
        check_raster_fits(field.shape, settings)
        toolpaths = slice_field(field, settings)
        assert toolpaths.points[:, 0].max() > 4.0  # ends past the edge
        layer_metrics(toolpaths, field, layer=0, line_width_mm=width)  # the raster fits


def test_read_limited_holds_only_what_it_read(tmp_path, monkeypatch):
    """read_limited: a regular file at the limit is read whole, one byte over is refused; a stream is read
    in chunks (here of 3 bytes) up to the limit, so an endless one (/dev/zero) is refused without the
    whole limit reserved at once (``check /dev/zero`` under a memory cap raised a MemoryError: CI), and
    a stream that ends within the limit is read whole."""
    import threading

    from icfprint import scene

    monkeypatch.setattr(scene, "READ_CHUNK_BYTES", 3)
    exact = tmp_path / "exact.gcode"
    exact.write_bytes(b"G1 X1\n")
    assert scene.read_limited(exact, 6) == b"G1 X1\n"
    assert scene.read_limited(exact, 5) is None
    assert scene.read_limited(Path("/dev/zero"), 10) is None
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    writer = threading.Thread(target=lambda: fifo.write_bytes(b"G1 X2 Y3\n"))
    writer.start()
    try:
        assert scene.read_limited(fifo, 100) == b"G1 X2 Y3\n"
    finally:
        writer.join(timeout=10)


def test_a_device_as_a_grid_file_is_named_as_no_regular_file(tmp_path):
    """pattern.file = /dev/zero (it exists, but is no file or folder) is bad input that says so; it read
    "does not exist"."""
    scene = tmp_path / "z.toml"
    scene.write_text('name = "z"\n[pattern]\nkind = "grid"\nfile = "/dev/zero"\n[outputs]\nwant = ["paths"]\n')
    code, _, err = cli(["run", scene, "--out", tmp_path / "out"])
    assert_bad_input(code, err, ["/dev/zero"])
    assert "is not a regular file" in err
    assert snapshot(tmp_path / "out") == {}
