"""The stage pipeline: a literal table of stages, each declaring what it needs.

A scene's wanted outputs name the stages they need; only those stages (and what they need, transitively)
run. Every other stage is listed as skipped with the reason. The mechanism here is generic (it knows
nothing of folds or G-code): ``icfprint.stages`` holds the real table, and the tests drive this module
with counting fake stages to prove that an output's unrelated stages never run.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

Needs = tuple[str, ...] | Callable[[Any, tuple[str, ...]], tuple[str, ...]]


@dataclass(frozen=True, kw_only=True)
class Stage:
    name: str
    needs: Needs  # stage names whose results this stage reads; or a function (scene, want) -> names
    run: Callable[[Any, Mapping[str, Any]], Any]  # (scene, results so far) -> this stage's result
    skip_reason: Callable[[Any], str | None] = lambda scene: None  # why this stage cannot run for a scene
    label: str = ""  # one line for --explain
    blame: Callable[[Any], str] | None = None  # the scene keys to name when this stage rejects its input

    def needed(self, scene, want: tuple[str, ...]) -> tuple[str, ...]:
        return self.needs(scene, want) if callable(self.needs) else self.needs


class StageInputError(ValueError):
    """A stage found its input unusable (bad input, exit 2); the message names the scene keys to check."""


class LaterStageInput(ValueError):
    """Raised by a stage that checks, ahead of time, the input of a later stage (``stage``): blamed on
    that stage's keys (the slice checks the part's fit on the bed before its slice, for the plan)."""

    def __init__(self, stage: str, message: str):
        super().__init__(message)
        self.stage = stage


@dataclass(frozen=True, kw_only=True)
class Output:
    name: str
    stages: Needs  # stages this output reads directly (or a function (scene, want) -> names)
    doc: str = ""

    def needed(self, scene, want: tuple[str, ...]) -> tuple[str, ...]:
        return self.stages(scene, want) if callable(self.stages) else self.stages


@dataclass(frozen=True, kw_only=True)
class Plan:
    want: tuple[str, ...]
    run: tuple[str, ...]  # in table order
    skipped: tuple[tuple[str, str], ...]  # (stage, reason), in table order
    produced: tuple[str, ...]  # wanted outputs whose stages all run
    missing: tuple[tuple[str, str], ...]  # (output, reason) for wanted outputs that cannot be produced


@dataclass(frozen=True, kw_only=True)
class Execution:
    plan: Plan
    results: dict[str, Any]
    timings_s: dict[str, float] = field(default_factory=dict)


def plan_stages(stages: Sequence[Stage], outputs: Mapping[str, Output], want: Sequence[str], scene) -> Plan:
    """Decide which stages run for these wanted outputs, and why the others do not."""
    want = tuple(want)
    by_name = {s.name: s for s in stages}
    unknown = [w for w in want if w not in outputs]
    if unknown:
        raise ValueError(f"unknown output {unknown[0]!r}; valid outputs: {', '.join(outputs)}")

    def closure(names: tuple[str, ...], seen: set[str]) -> set[str]:
        for name in names:
            if name not in seen:
                seen.add(name)
                closure(by_name[name].needed(scene, want), seen)
        return seen

    required: dict[str, set[str]] = {w: closure(outputs[w].needed(scene, want), set()) for w in want}
    all_required = set().union(*required.values()) if required else set()

    blocked: dict[str, str] = {}  # stage -> reason it cannot run
    for stage in stages:  # table order is a topological order (checked below)
        if stage.name not in all_required:
            continue
        reason = stage.skip_reason(scene)
        if reason is None:
            for dep in stage.needed(scene, want):
                if dep in blocked:
                    reason = f"needs stage {dep!r}, which cannot run"
                    break
        if reason is not None:
            blocked[stage.name] = reason

    order = [s.name for s in stages]
    for stage in stages:
        for dep in stage.needed(scene, want):
            if order.index(dep) >= order.index(stage.name):
                raise ValueError(f"stage table out of order: {stage.name!r} needs later stage {dep!r}")

    run = tuple(n for n in order if n in all_required and n not in blocked)
    wanted_by_none = f"no wanted output needs it (want = [{', '.join(want)}])"
    skipped = tuple((n, blocked.get(n, wanted_by_none)) for n in order if n not in run)
    produced, missing = [], []
    for w in want:
        bad = sorted(required[w] & set(blocked), key=order.index)
        if bad:
            missing.append((w, f"stage {bad[0]!r} cannot run: {blocked[bad[0]]}"))
        else:
            produced.append(w)
    return Plan(want=want, run=run, skipped=skipped, produced=tuple(produced), missing=tuple(missing))


def execute(plan: Plan, stages: Sequence[Stage], scene, *, on_stage: Callable[[str], None] | None = None
            ) -> Execution:
    """Run the planned stages in order; each reads the results of the stages it needs."""
    by_name = {s.name: s for s in stages}
    results: dict[str, Any] = {}
    timings: dict[str, float] = {}
    for name in plan.run:
        if on_stage is not None:
            on_stage(name)
        stage = by_name[name]
        start = time.perf_counter()
        try:
            results[name] = stage.run(scene, results)
        except ValueError as exc:  # the physics and slicing modules reject bad values with ValueError
            if isinstance(exc, LaterStageInput):
                owner = by_name[exc.stage]
                raise StageInputError(f"{exc} (stage {owner.name}, checked before stage {name}: "
                                      f"check {owner.blame(scene)})") from exc
            if stage.blame is None:
                raise
            raise StageInputError(f"{exc} (stage {name}: check {stage.blame(scene)})") from exc
        timings[name] = time.perf_counter() - start
    return Execution(plan=plan, results=results, timings_s=timings)
