"""A newcomer's first minutes: the README's two commands, exactly as written, on a fresh clone
with nothing beside it (no ../shared) in a new virtual environment.

The inner test run is the whole suite; it skips this test (it would recurse), and the outer
assertion checks that nothing else skipped but the full-tmpfs test on a machine that cannot
mount one, so missing data can never hide a test.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
INNER = "USDRIG_FRESH_CLONE"  # set in the inner run


def _what_failed(text: str) -> str:
    """pytest's failure lines first, then the output's tail without pip's index chatter (its
    'Location ... is ignored' warnings filled the whole tail and hid which test failed)."""
    lines = [line for line in text.splitlines() if "is ignored: it is neither a file nor a directory" not in line]
    failed = [line for line in lines if line.startswith(("FAILED ", "ERROR "))]
    return "\n".join(failed[:40] + ["..."] + lines[-60:])[-6000:]


def readme_commands() -> list[str]:
    """The README's opening ```bash blocks: install + main job, install test extras + tests."""
    blocks = re.findall(r"^```bash\n(.*?)^```", (REPO / "README.md").read_text(), re.S | re.M)
    return [b.strip() for b in blocks[:2]]


def test_readme_opens_with_the_two_commands():
    main_job, tests = readme_commands()
    assert main_job.startswith("pip install . &&") and "usdrig build" in main_job
    assert tests == 'pip install ".[test]" && python -m pytest -q'


@pytest.mark.slow
def test_readme_commands_work_on_a_fresh_clone(tmp_path):
    if os.environ.get(INNER):
        pytest.skip("this is the fresh clone's own run of the suite (it would recurse)")
    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.fail("the fresh-clone test needs git and a git checkout")
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "--quiet", str(REPO), str(clone)], check=True)
    assert not (clone.parent / "shared").exists()
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "PYTEST", "VIRTUAL_ENV"))}
    env.update(PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}", VIRTUAL_ENV=str(venv), **{INNER: "1"},
               PYTEST_ADDOPTS="-rs -p no:cacheprovider")
    outputs = []
    for command in readme_commands():
        run = subprocess.run(["bash", "-c", command], cwd=clone, env=env, capture_output=True, text=True,
                             timeout=1500)
        outputs.append(run.stdout)
        assert run.returncode == 0, f"`{command}` failed ({run.returncode}):\n{_what_failed(run.stdout + run.stderr)}"
    assert (clone / "rig.usda").is_file()
    summary = outputs[1].strip().splitlines()[-1]  # pytest's last line: "N passed, 1 skipped in ..."
    assert re.search(r"\d+ passed", summary), summary
    skipped = re.findall(r"^SKIPPED \[\d+\] (.*)$", outputs[1], re.M)
    # only this test skips itself; a machine that cannot mount a tmpfs skips the full-disk
    # test (the ENOSPC-injection test still runs); nothing ever skips for want of data
    allowed = ("fresh clone", "cannot mount a tmpfs")
    assert any("fresh clone" in s for s in skipped), skipped
    assert all(any(a in s for a in allowed) for s in skipped), skipped
    assert not re.search(r"\b\d+ (failed|errors?)\b", summary), summary  # "1 xfailed" is no failure
