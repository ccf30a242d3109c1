"""Reading a batch manifest (JSON or TOML) into checked jobs, or one line saying what is wrong.

A manifest is data a pipeline writes, so every field is checked before anything runs:
an unknown kind or key, a value of the wrong type, two jobs writing one file, a name
that is missing or taken all stop the batch with `MANIFEST:jobs[i]: what is wrong`
(exit 2), as a bad input stops any command. Paths are relative to the manifest's folder,
so a manifest and its files move together (to a farm's shared storage, for instance).
The format is in docs/batch.md.
"""
from __future__ import annotations

import json
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..atomic import shown
from ..errors import UsdrigError
from .kinds import KINDS

COMMON = ("kind", "name", "input", "output", "after")


@dataclass(frozen=True)
class Job:
    """One job: absolute paths for the worker, the manifest's own spelling for messages."""

    index: int  # position in the manifest's jobs list (farm tasks name jobs by it)
    name: str
    kind: str
    input: Path
    output: Path | None
    options: dict  # every option of the kind, defaults filled in, path options absolute
    after: tuple[str, ...]  # the names (or outputs) of jobs to run first, as written
    shown: str  # the input as the manifest writes it
    target: str | None  # the output as the manifest writes it

    def reads(self) -> list[Path]:
        """The files this job reads: its input and its path options (a path, or a list of them)."""
        files = [self.input]
        for name, option in KINDS[self.kind].options.items():
            value = self.options[name]
            if option.path and value:
                files += value if isinstance(value, list) else [value]
        return files


def key(path: Path) -> str:
    """One spelling per file, for comparing paths (links resolved, a file not there yet too)."""
    return os.path.realpath(path)


def _load(path: Path) -> dict:
    try:
        text = path.read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise UsdrigError(f"{shown(path)}: cannot read the manifest ({reason})") from None
    suffix = path.suffix.lower()
    try:
        if suffix == ".toml":
            data = tomllib.loads(text)
        elif suffix == ".json":
            data = json.loads(text)
        else:
            raise UsdrigError(f"{shown(path)}: a manifest is a .json or .toml file")
    except tomllib.TOMLDecodeError as exc:
        raise UsdrigError(f"{shown(path)}: not valid TOML ({exc})") from None
    except json.JSONDecodeError as exc:
        raise UsdrigError(f"{shown(path)}: not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})") \
            from None
    if not isinstance(data, dict):
        raise UsdrigError(f"{shown(path)}: the manifest must be a table (object) with a 'jobs' list")
    return data


def read(path: str | os.PathLike) -> list[Job]:
    """The jobs of a manifest file, checked (dependencies are graph.plan's)."""
    path = Path(path)
    data = _load(path)
    unknown = sorted(set(data) - {"jobs", "defaults"})
    if unknown:
        raise UsdrigError(f"{shown(path)}: unknown top-level key(s) {', '.join(unknown)} (jobs, defaults)")
    entries = data.get("jobs")
    if not isinstance(entries, list) or not entries:
        raise UsdrigError(f"{shown(path)}: the manifest needs a non-empty 'jobs' list")
    defaults = data.get("defaults", {})
    if not isinstance(defaults, dict) or not all(k in KINDS and isinstance(v, dict) for k, v in defaults.items()):
        raise UsdrigError(f"{shown(path)}: 'defaults' must map job kinds ({', '.join(KINDS)}) to tables of options")
    base = path.absolute().parent  # absolute: a Dask worker's folder is not ours
    jobs = []
    for i, entry in enumerate(entries):
        where = f"{shown(path)}:jobs[{i}]"
        if not isinstance(entry, dict):
            raise UsdrigError(f"{where}: a job must be a table (object)")
        kind = entry.get("kind")
        if kind not in KINDS:
            raise UsdrigError(f"{where}: 'kind' must be one of {', '.join(KINDS)}, not {kind!r}")
        jobs.append(make_job(i, {**defaults.get(kind, {}), **entry}, base, where))
    return unique(jobs, shown(path))


def _absolute(base: Path, value: str) -> Path:
    return Path(os.path.normpath(base / value))


def make_job(index: int, fields: dict, base: Path, where: str) -> Job:
    """A checked job from a manifest entry (or a shorthand's arguments); paths relative to `base`."""
    kind = KINDS[fields["kind"]]
    allowed = COMMON + tuple(kind.options)
    unknown = sorted(set(fields) - set(allowed))
    if unknown:
        raise UsdrigError(f"{where}: unknown key(s) {', '.join(unknown)} for a {fields['kind']} job "
                          f"(keys: {', '.join(allowed)})")
    for name in ("input", "output") if kind.output_required else ("input",):
        if name not in fields:
            raise UsdrigError(f"{where}: a {fields['kind']} job needs '{name}'")
    text = {}
    for name in ("input", "output", "name"):
        if name in fields:
            value = fields[name]
            if not isinstance(value, str) or not value:
                raise UsdrigError(f"{where}: '{name}' must be a non-empty string, not {value!r}")
            text[name] = value
    after = fields.get("after", [])
    if not isinstance(after, list) or not all(isinstance(a, str) and a for a in after):
        raise UsdrigError(f"{where}: 'after' must be a list of job names (or their outputs)")
    options = {}
    for name, option in kind.options.items():
        if name not in fields:
            if option.required:
                raise UsdrigError(f"{where}: a {fields['kind']} job needs '{name}'")
            options[name] = option.default
            continue
        value = option.check(fields[name], f"{where}: {name}")
        if option.path:
            value = [_absolute(base, v) for v in value] if isinstance(value, list) else _absolute(base, value)
        options[name] = value
    name = text.get("name") or text.get("output") or f"{fields['kind']} {text['input']}"
    if name.isdigit():
        raise UsdrigError(f"{where}: a job name may not be a number ('{name}': numbers name jobs by position)")
    output = _absolute(base, text["output"]) if "output" in text else None
    return Job(index, name, fields["kind"], _absolute(base, text["input"]), output, options, tuple(after),
               text["input"], text.get("output"))


def unique(jobs: list[Job], source: str) -> list[Job]:
    """The jobs, if no two share a name or an output and none writes its own input."""
    names: dict[str, int] = {}
    outputs: dict[str, int] = {}
    for job in jobs:
        where = f"{source}:jobs[{job.index}]"
        if job.name in names:
            raise UsdrigError(f"{where}: the name '{shown(job.name)}' is taken by jobs[{names[job.name]}]")
        names[job.name] = job.index
        if job.output is None:
            continue
        out = key(job.output)
        if out in outputs:
            raise UsdrigError(f"{where}: jobs[{outputs[out]}] writes {shown(job.target)} too")
        if out in {key(p) for p in job.reads()}:
            raise UsdrigError(f"{where}: the output {shown(job.target)} is the job's own input")
        outputs[out] = job.index
    return jobs
