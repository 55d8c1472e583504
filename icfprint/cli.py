"""Command line: ``icfprint run | predict | slice | calibrate | check | bench``.

Exit status 0 on success, 2 on bad input (one line on stderr starting ``error:`` that names the key or
argument and the valid choices; never a traceback), 1 on an internal failure. The only module besides
``output`` and ``report`` that touches stdout, stderr or files.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import Sequence

from . import __version__

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT = 0, 1, 2


class BadInput(ValueError):
    """A command-line argument that cannot be used."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse's own errors: same format and status as ours
        raise BadInput(f"{message} (see `{self.prog} --help`)")


def _negative_value_hint(message: str, argv: Sequence[str]) -> str:
    """argparse reads a value starting with '-' as an option (review: `--speeds -1,2` was "expected one
    argument"): where the arguments hold one, say how to write it."""
    if "expected one argument" in message and any(re.match(r"-[\d.]", a) for a in argv):
        return message.replace("expected one argument",
                               "expected one argument (a value starting with '-' is written --option=VALUE)")
    return message


def _csv_list(convert):
    # (argparse names the option itself: "argument --only: ..."; naming it here too printed it twice)
    def parse(text: str):
        items = [t.strip() for t in text.split(",")]
        if not any(items):
            raise argparse.ArgumentTypeError(f"give a comma-separated list, got {text!r}")
        if not all(items):  # (review: "3,,5" was read as 3,5)
            raise argparse.ArgumentTypeError(f"empty item in the comma-separated list {text!r}")
        try:
            return tuple(convert(t) for t in items)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a list of numbers: {text!r}") from None
    return parse


def _parser() -> argparse.ArgumentParser:
    from .scene import OUTPUTS

    p = _Parser(prog="icfprint", description="LCE director patterns to G-code, with fold shape predictions.")
    p.add_argument("--version", action="version", version=f"icfprint {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    def scene_cmd(name: str, help_: str, optional_scene: bool):
        c = sub.add_parser(name, help=help_, description=help_)
        c.add_argument("scene", nargs="?" if optional_scene else None, metavar="SCENE.toml",
                       help="scene file" + (" (default: the bundled default scene)" if optional_scene else ""))
        c.add_argument("--out", metavar="DIR", default="gcode_out", help="output folder (default: gcode_out)")
        c.add_argument("--json", action="store_true", help="print the JSON report to stdout")
        return c

    run = scene_cmd("run", "run every stage the scene's outputs need", optional_scene=True)
    run.add_argument("--only", metavar="OUT[,OUT...]", type=_csv_list(str),
                     help=f"replace the scene's [outputs] want; outputs: {', '.join(OUTPUTS)}")
    run.add_argument("--explain", action="store_true", help="print the stage plan without running it")
    run.add_argument("--print-config", action="store_true", help="print the fully resolved scene as TOML")
    scene_cmd("predict", "run without the gcode and paths outputs", optional_scene=False)
    scene_cmd("slice", "run only the gcode and paths outputs", optional_scene=False)

    cal = sub.add_parser("calibrate", help="calibration print: a grid of line samples (SI Fig S8)")
    cal.add_argument("scene", nargs="?", metavar="SCENE.toml")
    cal.add_argument("--speeds", type=_csv_list(float), metavar="MM_S,...")
    cal.add_argument("--spacings", type=_csv_list(float), metavar="MM,...")
    cal.add_argument("--priming", type=_csv_list(float), metavar="S,...")
    cal.add_argument("--printer", metavar="P", help="printer profile: its stock values, with the [printer] keys the scene sets")
    cal.add_argument("--out", metavar="DIR", default="gcode_out")
    cal.add_argument("--json", action="store_true", help="print the JSON report to stdout")

    chk = sub.add_parser("check", help="validate a G-code file")
    chk.add_argument("file", metavar="FILE.gcode")
    chk.add_argument("--printer", metavar="P", default=None, help="printer profile (default: from the file header)")
    chk.add_argument("--json", action="store_true")

    bench = sub.add_parser("bench", help="accuracy-vs-time tables")
    bench.add_argument("--quick", action="store_true", help="a reduced benchmark (seconds)")
    # the metavar lists the commands (as added above), so that a missing one is refused with the valid choices
    sub.metavar = "{" + ",".join(sub.choices) + "}"
    return p


def _load(scene_arg: str | None):
    from .scene import default_scene, load_scene

    return default_scene() if scene_arg is None else load_scene(scene_arg)


def _cmd_scene(args, want_override=None, drop=()) -> int:
    import dataclasses

    from . import report as report_mod
    from .runner import explain, explain_plan, plan_for, run_scene, unproducible
    from .scene import SceneError, dump_scene, OUTPUTS

    scene = _load(args.scene)
    want = tuple(scene.outputs.want)
    if want_override is not None:
        bad = [w for w in want_override if w not in OUTPUTS]
        if bad:
            raise SceneError(f"--only {bad[0]!r} is not an output; valid outputs: {', '.join(OUTPUTS)}")
        want = tuple(dict.fromkeys(want_override))
    if drop:
        # nothing left (a scene that wants only G-code): a fold's prediction, a pattern's preview (a
        # pattern has no prediction, and asking for one is refused as an output it cannot give)
        want = tuple(w for w in want if w not in drop) or (("prediction",) if scene.fold is not None else ("preview",))
    scene = dataclasses.replace(scene, outputs=dataclasses.replace(scene.outputs, want=want))
    if getattr(args, "print_config", False) and (args.explain or args.json):
        # (review: --explain was ignored, and --json printed TOML)
        raise BadInput(f"--print-config prints the scene as TOML; it cannot be combined with "
                       f"{'--explain' if args.explain else '--json'}")
    if getattr(args, "print_config", False):
        sys.stdout.write(dump_scene(scene))
        return EXIT_OK
    if scene.calibration_only:
        # run/predict/slice of such a scene would print the default S+ fold and ignore [calibration];
        # --explain is refused too, as the run it would explain is (audit: it explained an S+ fold, exit 0)
        raise SceneError(f"{args.scene} describes a calibration print ([calibration] and no [fold], "
                         f"[pattern] or [ridge]): run it with `icfprint calibrate {args.scene}`")
    if getattr(args, "explain", False):
        # --json: the plan as JSON, as a script passing --json reads every other answer (CLI audit)
        sys.stdout.write(json.dumps(explain_plan(scene), indent=2) + "\n" if args.json else explain(scene))
        refused = unproducible(scene, plan_for(scene))
        if refused is not None:  # the same exit status as the run it explains (CLI fuzz: it was 0)
            raise SceneError(refused)
        return EXIT_OK
    result = run_scene(scene, out_dir=args.out, progress=sys.stdout.isatty() and not args.json)
    return _emit(args, result, report_mod.summary)


def _emit(args, result, summary) -> int:
    """The JSON report with --json, otherwise the short human summary."""
    if args.json:
        sys.stdout.write(json.dumps(result.report, indent=2) + "\n")
    else:
        sys.stdout.write(summary(result.report, result.files))
    return EXIT_OK


def _cmd_calibrate(args) -> int:
    from .runner import run_calibration

    scene = None if args.scene is None else _load(args.scene)
    from .report import calibration_summary

    result = run_calibration(scene, speeds=args.speeds, spacings=args.spacings, priming=args.priming,
                             printer=args.printer, out_dir=args.out)
    return _emit(args, result, calibration_summary)


def _cmd_check(args) -> int:
    from .runner import check_file

    ok, text, data = check_file(args.file, printer=args.printer, progress=sys.stderr.isatty() and not args.json)
    sys.stdout.write(json.dumps(data, indent=2) + "\n" if args.json else text)
    return EXIT_OK if ok else EXIT_BAD_INPUT


def _cmd_bench(args) -> int:
    from .bench import run_bench

    text, _ = run_bench(quick=args.quick)
    sys.stdout.write(text if text.endswith("\n") else text + "\n")
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    from .output import OutputError
    from .scene import SceneError

    try:
        argv = list(sys.argv[1:] if argv is None else argv)
        args = _parser().parse_args(argv)
        if args.command == "run":
            return _cmd_scene(args, want_override=args.only)
        if args.command == "predict":
            return _cmd_scene(args, drop=("gcode", "paths"))
        if args.command == "slice":
            return _cmd_scene(args, want_override=("gcode", "paths"))
        if args.command == "calibrate":
            return _cmd_calibrate(args)
        if args.command == "check":
            return _cmd_check(args)
        return _cmd_bench(args)
    except SystemExit as exc:  # --help / --version
        return int(exc.code or 0)
    except (BadInput, SceneError, OutputError, ValueError) as exc:
        sys.stderr.write(f"error: {_negative_value_hint(_one_line(exc), argv)}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        sys.stderr.write("error: interrupted; no output file was written\n")
        return EXIT_INTERNAL
    except Exception as exc:  # an internal failure: say what, without a traceback for users
        sys.stderr.write(f"error: internal failure ({type(exc).__name__}: {_one_line(exc)}); "
                         "please report it with the scene file\n")
        return EXIT_INTERNAL


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
