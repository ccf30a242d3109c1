"""The job kinds a manifest may name, one registry entry each: its options and what runs it.

Each kind runs the library function of its command (`usdrig bake` -> usdrig.bake.bake),
imported inside the job, so a batch writes the bytes the single command writes, through
the same atomic writers, and the process that plans a batch never loads the evaluator. A
new command becomes a job kind with one `KINDS` entry: its options (name -> check and
default, the checks naming the manifest entry in their one-line errors) and a function
from the job to the files it wrote, as `export` is: its shots a list of paths (`anims`,
inputs like any path option), its choices checked before anything runs.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from ..checks import number, numbers_of
from ..errors import UsdrigError


def _flag(value, what: str) -> bool:
    if not isinstance(value, bool):
        raise UsdrigError(f"{what} must be true or false, not {value!r}")
    return value


def _whole(value, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise UsdrigError(f"{what} must be a whole number, not {value!r}")
    return value


def _text(value, what: str) -> str:
    if not isinstance(value, str) or not value:
        raise UsdrigError(f"{what} must be a non-empty string, not {value!r}")
    return value


def _texts(value, what: str) -> list[str]:
    if not isinstance(value, list) or not value:
        raise UsdrigError(f"{what} must be a non-empty list of strings, not {value!r}")
    return [_text(v, what) for v in value]


def _one_of(*choices) -> Callable[[Any, str], Any]:
    def check(value, what: str):
        if not any(type(value) is type(c) and value == c for c in choices):  # 4, not 4.0 or True
            raise UsdrigError(f"{what} must be one of {', '.join(map(str, choices))}, not {value!r}")
        return value

    return check


def _naming(value, what: str) -> str:
    from ..export.profiles import PROFILES  # the export package only when a manifest names a profile

    return _one_of(*PROFILES)(value, what)


def _no_scale(value, what: str) -> str:
    from ..export.command import SCALE_MODES

    return _one_of(*SCALE_MODES)(value, what)


def _frames(value, what: str) -> tuple[float, float, float]:
    start, end, step = numbers_of(value, f"{what} ([start, end, step])", 3)
    number(step, f"{what} step", positive=True)
    return start, end, step


@dataclass(frozen=True)
class Option:
    check: Callable[[Any, str], Any]
    default: Any = None
    path: bool = False  # files the job reads (a path, or a list with check=_texts): relative to the
    # manifest, inputs of up-to-date checks, and a job writing one of them runs first
    required: bool = False


def _path(required: bool = False) -> Option:
    return Option(_text, None, path=True, required=required)


@dataclass(frozen=True)
class Kind:
    run: Callable  # (job) -> (files written, UsdrigError of a failure after writing, or None)
    options: dict[str, Option] = field(default_factory=dict)
    output_required: bool = True
    into_folder: Callable[[str], str] | None = None  # output file name in a folder (the shorthands)


def _build(job):
    from ..build import build

    return build(job.input, job.output, job.options["keep_asymmetry"]).files, None


def _bake(job):
    from ..bake import bake

    o = job.options
    return [bake(job.input, job.output, o["start"], o["end"], o["step"], True, o["sublayer"]).file], None


def _bind(job):
    from ..bind import bind

    o = job.options
    return bind(job.input, o["mesh"], job.output, o["max_influences"], o["method"], True).files, None


def _export(job):
    from ..export import export

    o = job.options
    return export(job.input, job.output, o["anims"] or [], o["naming"], o["merge_twist"], o["root_motion"],
                  o["no_scale"], o["max_influences"]).files, None


def _render(job):
    from ..render import render

    o = job.options
    frames = tuple(o["frames"]) if o["frames"] is not None else None
    render(job.input, job.output, view=o["view"], time=o["time"], size=o["size"], mesh=o["mesh"],
           labels=o["labels"], frames=frames)
    return [job.output], None


def _validate(job):
    """The report `usdrig validate FILE --format json` prints, naming the file as the
    manifest does; findings fail the job with exit 1, as they fail the command."""
    from .. import validate as checks
    from ..atomic import AtomicWriter

    report = checks.validate(job.input, job.options["rules"])
    report.file = job.shown
    data = report.as_dict()
    files = []
    if job.output is not None:
        with AtomicWriter(protected=[job.input]) as writer:
            writer.add_text(job.output, json.dumps(data, indent=2) + "\n")
        files.append(job.output)
    errors, warnings = data["counts"]["error"], data["counts"]["warning"]
    if errors or (job.options["strict"] and warnings):
        return files, UsdrigError(f"{job.shown}: {errors} error(s), {warnings} warning(s)", exit_code=1)
    return files, None


def _rig_name(name: str) -> str:
    """hero.widgets.usda -> hero.usda (any other name is kept: w.usda -> w.usda)"""
    path = Path(name)
    stem = path.stem.removesuffix(".widgets") or path.stem
    return f"{stem}{path.suffix}"


def _anim_name(name: str) -> str:
    """s01.usda -> s01.anim.usda"""
    path = Path(name)
    return f"{path.stem}.anim{path.suffix}"


KINDS: dict[str, Kind] = {
    "build": Kind(_build, {"keep_asymmetry": Option(_flag, False)}, into_folder=_rig_name),
    "validate": Kind(_validate, {"rules": Option(_texts), "strict": Option(_flag, False)}, output_required=False),
    "bake": Kind(_bake, {"start": Option(number), "end": Option(number), "step": Option(number, 1.0),
                         "sublayer": Option(_flag, True)}, into_folder=_anim_name),
    "bind": Kind(_bind, {"mesh": _path(required=True), "max_influences": Option(_whole, 4),
                         "method": Option(_text, "heat")}),
    "export": Kind(_export, {"anims": Option(_texts, path=True), "naming": Option(_naming),
                             "merge_twist": Option(_flag, False), "root_motion": Option(_flag, False),
                             "no_scale": Option(_no_scale), "max_influences": Option(_one_of(4, 8), 4)}),
    "render": Kind(_render, {"view": Option(_text, "front"), "time": Option(number, 0.0),
                             "size": Option(_text, "1600x1200"), "mesh": _path(), "labels": Option(_flag, False),
                             "frames": Option(_frames)}),
}
