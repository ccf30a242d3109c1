"""An Open Job Description template of a manifest, for farm managers that run OpenJD.

One step per job kind, one task per job: the task parameter `Job` is the job's position
in the manifest, and each task runs `usdrig batch MANIFEST --job N` on a farm worker, the
library call a local pool makes, so a farm writes the same bytes. Steps depend on the
steps of the jobs they run after. Where kinds wait on each other both ways (a render of a
rig before a build that needs that render), a kind's jobs are split into one step per
depth in the job graph instead, which is always in order. The manifest is a PATH job
parameter (its default: the manifest's path from the template's folder), so farms map
it to their workers' storage.

The template is written as YAML without a YAML library: block mappings and lists, every
string double-quoted with JSON's escapes (which YAML's double-quoted strings share).
"""
from __future__ import annotations

import json
import os
import re
from pathlib import Path

from ..errors import UsdrigError
from .graph import Plan

SPEC = "jobtemplate-2023-09"


def _ranges(indices: list[int]) -> str:
    """[0, 1, 2, 5, 7, 8] -> '0-2,5,7-8' (an OpenJD integer range expression)."""
    parts, start = [], None
    for i, value in enumerate(indices):
        if start is None:
            start = value
        if i + 1 == len(indices) or indices[i + 1] != value + 1:
            parts.append(str(start) if start == value else f"{start}-{value}")
            start = None
    return ",".join(parts)


def _groups(plan: Plan) -> dict[str, list[int]]:
    """Step name -> job indices: by kind, or by kind and depth where kinds wait on each other."""
    kinds = {job.kind for job in plan.jobs}
    waits = {k: set() for k in kinds}
    for job in plan.jobs:
        waits[job.kind] |= {plan.jobs[n].kind for n in plan.needs[job.index]}
    key = {job.index: job.kind for job in plan.jobs}
    if _cyclic(waits):
        depth: dict[int, int] = {}
        for i in plan.order:
            depth[i] = 1 + max((depth[n] for n in plan.needs[i]), default=0)
        key = {i: f"{plan.jobs[i].kind}-{d}" for i, d in depth.items()}
    groups: dict[str, list[int]] = {}
    for i in plan.order:
        groups.setdefault(key[i], []).append(i)
    return groups


def _cyclic(waits: dict[str, set[str]]) -> bool:
    state: dict[str, int] = {}

    def visit(k: str) -> bool:
        state[k] = 1
        for w in waits[k]:
            if state.get(w) == 1 or (w not in state and visit(w)):
                return True
        state[k] = 2
        return False

    return any(k not in state and visit(k) for k in sorted(waits))


def template(plan: Plan, manifest: str | os.PathLike, where: str | os.PathLike, force: bool = False) -> dict:
    """The template of a plan, to be written at `where` (the manifest's default path is
    relative to it, as OpenJD asks: template and manifest travel together)."""
    groups = _groups(plan)
    step_of = {i: name for name, indices in groups.items() for i in indices}
    steps = []
    for name, indices in groups.items():
        after = sorted({step_of[n] for i in indices for n in plan.needs[i]} - {name})
        args = ["batch", "{{Param.Manifest}}", "--job", "{{Task.Param.Job}}", "--quiet"] + (["--force"] if force else [])
        step = {"name": name,
                "parameterSpace": {"taskParameterDefinitions": [
                    {"name": "Job", "type": "INT", "range": _ranges(sorted(indices))}]},
                "script": {"actions": {"onRun": {"command": "usdrig", "args": args}}}}
        if after:
            step["dependencies"] = [{"dependsOn": a} for a in after]
        steps.append(step)
    title = re.sub(r"[^\w .-]", "_", os.path.basename(manifest))[:100] or "manifest"
    return {"specificationVersion": SPEC, "name": f"usdrig batch {title}",
            "parameterDefinitions": [{"name": "Manifest", "type": "PATH", "objectType": "FILE", "dataFlow": "IN",
                                      "default": Path(os.path.relpath(os.path.abspath(manifest),
                                                                      os.path.dirname(os.path.abspath(where))))
                                      .as_posix(),
                                      "description": "The usdrig batch manifest (JSON or TOML)."}],
            "steps": steps}


def yaml_text(value, indent: int = 0) -> str:
    """Block YAML of plain data (dicts, lists, strings, numbers, booleans)."""
    pad = " " * indent
    if isinstance(value, dict):
        out = []
        for k, v in value.items():
            if isinstance(v, (dict, list)) and v:
                out.append(f"{pad}{_key(k)}:\n{yaml_text(v, indent + 2)}")
            else:
                out.append(f"{pad}{_key(k)}: {_scalar(v)}\n")
        return "".join(out)
    if isinstance(value, list):
        out = []
        for v in value:
            if isinstance(v, (dict, list)) and v:
                text = yaml_text(v, indent + 2)
                out.append(f"{pad}- {text[indent + 2:]}")
            else:
                out.append(f"{pad}- {_scalar(v)}\n")
        return "".join(out)
    return f"{pad}{_scalar(value)}\n"


def _key(name: str) -> str:
    return name if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name) else json.dumps(name, ensure_ascii=False)


def _scalar(value) -> str:
    if isinstance(value, (dict, list)):
        return "{}" if isinstance(value, dict) else "[]"
    if isinstance(value, (bool, int, float, str)) or value is None:
        return json.dumps(value, ensure_ascii=False)
    raise UsdrigError(f"cannot write {type(value).__name__} into an OpenJD template")
