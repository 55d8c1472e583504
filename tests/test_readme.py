"""Every shell command in README.md runs, from the repository root, and writes the files the README promises.

The commands are read from the README's ```sh blocks (nothing is typed twice here), so a command added to the
README that fails makes this test fail. Only the two quick-start install-and-test commands are not run (they
install the package and run this very suite); their text is checked instead. Outputs are redirected: every
``--out DIR`` and every ``/tmp/...`` argument is moved into ``tmp_path`` consistently, so ``check`` reads the
G-code that the earlier ``slice`` wrote; scene commands without ``--out`` get one, so nothing lands in the checkout.

The files expected of a command are derived from the README's own output table (output -> files) and from the
scene's ``[outputs] want`` as the README describes it, never from icfprint's code.
"""
from __future__ import annotations

import json
import re
import shlex
import tomllib
from pathlib import Path

import pytest

from icfprint.cli import main

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
QUICK_START = ("pip install . && icfprint run", "pip install '.[test]' && python -m pytest")
SCENE_COMMANDS = ("run", "predict", "slice", "calibrate")


def _sh_blocks(text: str) -> list[str]:
    return re.findall(r"^```sh[ \t]*\n(.*?)^```", text, flags=re.S | re.M)


def _commands(block: str) -> list[str]:
    lines = [line.strip() for line in block.splitlines()]
    return [line for line in lines if line and not line.startswith("#")]


def _section(text: str, title: str) -> str:
    match = re.search(rf"^## {re.escape(title)}[ \t]*\n(.*?)(?=^## |\Z)", text, flags=re.S | re.M)
    assert match, f"README has no '## {title}' section"
    return match.group(1)


def _readme_commands() -> list[str]:
    return [c for block in _sh_blocks(README) for c in _commands(block) if c not in QUICK_START]


def _output_table() -> dict[str, list[str]]:
    """README table 'output in [outputs] want | stages | files' -> {output: [file patterns with NAME]}."""
    table = {}
    for row in re.findall(r"^\| `(\w+)` \|[^|\n]*\|([^|\n]*)\|[ \t]*$", README, flags=re.M):
        output, files = row
        table[output] = re.findall(r"`(NAME[^`]*)`", files)
    assert {"prediction", "ridge", "mesh", "preview", "paths", "gcode"} <= set(table), table
    return table


def _readme_default_want(pattern: bool = False) -> list[str]:
    """The [outputs] want row's default: its leading list, or for a [pattern] scene the list its
    parenthesis gives ("(a `[pattern]` scene: gcode, paths, preview; ...)")."""
    row = re.search(r"^\| `\[outputs\] want` \| ([^|]*)\|", README, flags=re.M)
    assert row, "README scene-key table lacks the [outputs] want row"
    cell = row.group(1)
    if pattern:
        found = re.search(r"a `\[pattern\]` scene: ([^;)]*)", cell)
        assert found, "README's [outputs] want row no longer gives a [pattern] scene's default"
        cell = found.group(1)
    return [w.strip() for w in cell.split(" (")[0].split(",")]


def _expected_files(argv: list[str]) -> list[str]:
    """Files the README says a scene command writes (NAME.json plus the wanted outputs' files)."""
    command, rest = argv[0], argv[1:]
    scene_path = next((a for a in rest if a.endswith(".toml")), None)
    if scene_path is None:
        return []
    scene = tomllib.loads((ROOT / scene_path).read_text(encoding="utf-8"))
    name = scene.get("name", Path(scene_path).stem)
    if command == "calibrate":
        return [f"{name}.json"]  # "every command that takes a scene writes the report NAME.json"
    # README: a [ridge] scene's default want is ["ridge"]; otherwise the [outputs] want row's default
    want = scene.get("outputs", {}).get("want", ["ridge"] if "ridge" in scene else
                                        _readme_default_want(pattern="pattern" in scene))
    if command == "predict":
        want = [w for w in want if w not in ("gcode", "paths")]
    elif command == "slice":
        want = ["gcode", "paths"]
    if "--only" in rest:
        want = rest[rest.index("--only") + 1].split(",")
    table = _output_table()
    return [f"{name}.json"] + [f.replace("NAME", name) for w in want for f in table[w]]


def _redirect(argv: list[str], tmp: Path, default_out: str) -> list[str]:
    """Move --out folders and /tmp/... files into tmp (the same way for every command)."""
    def moved(arg: str) -> str:
        return str(tmp / arg[len("/tmp/"):]) if arg.startswith("/tmp/") else arg

    out = [moved(a) for a in argv]
    if "--out" in out:
        i = out.index("--out") + 1
        if not out[i].startswith(str(tmp)):
            out[i] = str(tmp / out[i])
    elif out[0] in SCENE_COMMANDS:
        out += ["--out", str(tmp / default_out)]
    return out


def _checkout_outputs() -> dict[str, int]:
    folder = ROOT / "gcode_out"
    return {p.name: p.stat().st_mtime_ns for p in folder.iterdir()} if folder.is_dir() else {}


def test_quick_start_holds_exactly_the_install_and_test_commands():
    blocks = _sh_blocks(_section(README, "Quick start"))
    assert [c for b in blocks for c in _commands(b)] == list(QUICK_START)


def test_readme_has_commands_to_run():
    commands = _readme_commands()
    # The README's examples say "each is run by the test suite": at least these are there today.
    assert len(commands) >= 8, commands
    assert all(c.startswith("icfprint ") for c in commands), (
        "every README command must be an icfprint command this test can run: "
        f"{[c for c in commands if not c.startswith('icfprint ')]}")


def test_every_readme_command_runs_and_writes_its_files(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)  # README paths (patterns/...) are relative to the checkout
    before = _checkout_outputs()
    for i, command in enumerate(_readme_commands()):
        argv = _redirect(shlex.split(command)[1:], tmp_path, default_out=f"default_out_{i}")
        code = main(argv)
        out, err = capsys.readouterr()
        assert code == 0, f"README command {command!r} exited {code}: {err}"
        assert "Traceback" not in err, command
        if "--json" in argv:
            report = json.loads(out)  # --json prints the report and nothing else
            assert isinstance(report, dict) and report.get("name"), command
        if "--print-config" in argv:
            assert tomllib.loads(out), command  # the resolved scene is TOML
        if "--explain" in argv or "--print-config" in argv:
            # the plan and the configuration are printed, nothing is written
            assert not Path(argv[argv.index("--out") + 1]).exists(), command
            assert out.strip(), command
            continue
        if argv[0] in SCENE_COMMANDS:
            folder = Path(argv[argv.index("--out") + 1])
            for name in _expected_files(argv):
                path = folder / name
                assert path.is_file() and path.stat().st_size > 0, f"{command!r} did not write {name}"
        else:
            assert out.strip(), f"{command!r} printed nothing"
    assert _checkout_outputs() == before, "a README command wrote into the checkout's gcode_out/"


def test_quick_start_default_run_writes_the_files_the_readme_lists(tmp_path, capsys, monkeypatch):
    """`icfprint run` (no argument) writes into gcode_out/ exactly the files named under Quick start."""
    paragraph = _section(README, "Quick start").split("```")[-1]
    match = re.search(r"writes into `([^`]+)/`:(.*?)\. The second", paragraph, flags=re.S)
    assert match, "Quick start no longer says which files the first command writes"
    folder, listing = match.groups()
    names: list[str] = []
    for token in re.findall(r"`([^`]+)`", listing):
        # "`NAME.stl` / `.ply`" abbreviates NAME.ply
        names.append(Path(names[-1]).stem + token if token.startswith(".") else token)
    assert len(names) >= 5, names
    monkeypatch.chdir(tmp_path)
    code = main(["run"])
    out, err = capsys.readouterr()
    assert code == 0, err
    for name in names:
        path = tmp_path / folder / name
        assert path.is_file() and path.stat().st_size > 0, f"default run did not write {folder}/{name}"
    # the README's table agrees with the Quick start list for the default scene's outputs
    default_name = names[0].rsplit(".", 1)[0]
    table = _output_table()
    from_table = {f"{default_name}.json"} | {f.replace("NAME", default_name)
                                              for w in _readme_default_want() for f in table[w]}
    assert from_table == set(names)



def test_the_readme_example_scene_table_is_the_gallery_table():
    """Review: the README's table of the example scenes had fallen behind benchmarks/results/gallery.md
    (432 paths for 428, 98.8 / 4.7 % for 98.9 / 4.8 %). Its rows must be gallery.md's, without the run-time
    column (``python benchmarks/make_gallery.py`` rewrites gallery.md; copy its rows here)."""
    gallery = (ROOT / "benchmarks" / "results" / "gallery.md").read_text(encoding="utf-8")
    want = {line.split("|")[1].strip(): "|".join(line.split("|")[:-2] + [""])
            for line in gallery.splitlines() if line.startswith("| ") and ".toml |" in line}
    have = {line.split("|")[1].strip(): line for line in README.splitlines()
            if line.startswith("| ") and ".toml |" in line and line.split("|")[1].strip() in want}
    assert len(want) >= 12 and have == want
