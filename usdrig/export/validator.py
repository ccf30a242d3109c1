"""`usdrig export --check`: the Khronos glTF Validator (npm's gltf-validator) run with node.

The validator is Khronos' own, compiled to JavaScript and published on npm; usdrig does
not bundle it. It is looked up in $USDRIG_GLTF_VALIDATOR (a folder an `npm install
--prefix FOLDER gltf-validator` filled), else in the working folder's node_modules and
npm's global folder (`npm install -g gltf-validator`). validate.js beside this module
runs it and hands back the report as JSON.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from ..errors import UsdrigError

ENV = "USDRIG_GLTF_VALIDATOR"
SEVERITIES = ("error", "warning", "info", "hint")
INSTALL = "npm install -g gltf-validator (or npm install --prefix DIR gltf-validator and set USDRIG_GLTF_VALIDATOR=DIR)"


@dataclass
class Report:
    file: str
    version: str
    counts: dict[str, int]  # severity -> number
    messages: list[tuple[str, str, str, str]]  # (severity, code, pointer, message)

    def lines(self) -> list[str]:
        out = [f"{sev:7} {code} {pointer}: {text}".replace(" : ", ": ") for sev, code, pointer, text in self.messages]
        summary = ", ".join(f"{self.counts[s]} {s}{'' if self.counts[s] == 1 else 's'}" for s in SEVERITIES)
        return out + [f"{self.file}: {summary} (Khronos glTF Validator {self.version})"]


def _folders() -> list[str]:
    if os.environ.get(ENV):
        return [os.environ[ENV]]
    folders = [os.getcwd()]
    npm = shutil.which("npm")
    if npm:
        found = subprocess.run([npm, "root", "-g"], capture_output=True, text=True, check=False)
        if found.returncode == 0 and found.stdout.strip():
            folders.append(str(Path(found.stdout.strip()).parent))
    return folders


def check(path: str | os.PathLike) -> Report:
    path = Path(path)
    if not path.is_file():
        raise UsdrigError(f"{path}: file not found")
    if path.suffix.lower() not in (".glb", ".gltf"):
        raise UsdrigError(f"{path}: not a .glb or .gltf file")
    node = shutil.which("node")
    if node is None:
        raise UsdrigError(f"{path}: --check needs node (Node.js) and the Khronos glTF Validator: {INSTALL}")
    script = Path(__file__).with_name("validate.js")
    run = subprocess.run([node, str(script), str(path), *_folders()], capture_output=True, text=True, check=False)
    if run.returncode == 3:
        raise UsdrigError(f"{path}: the Khronos glTF Validator is not installed: {INSTALL}")
    if run.returncode != 0:
        reason = (run.stderr.strip().splitlines() or ["no output"])[0]
        raise UsdrigError(f"{path}: the glTF Validator could not read the file ({reason})")
    report = json.loads(run.stdout)
    issues = report.get("issues", {})
    counts = {s: int(issues.get(f"num{s.capitalize()}s", 0)) for s in SEVERITIES}
    messages = [(SEVERITIES[m.get("severity", 0)], m.get("code", ""), m.get("pointer", ""), m.get("message", ""))
                for m in issues.get("messages", [])]
    return Report(str(path), str(report.get("validatorVersion", "?")), counts, messages)
