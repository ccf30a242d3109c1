"""A command is a whole process: what `usdrig build` and `usdrig bake` load to do their work.

Timings live in benchmarks/ (bench_build.py, bench_bake.py); these tests pin down the
imports that made the difference: no CLI framework, no plotting or meshing libraries for
build and bake, numba imported without scipy and its cached kernels loaded without its
context refresh (with scipy and numba's np.dot still working afterwards in the same
process), and one OpenBLAS thread where a command has no use for more.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HEAVY = {"numba", "matplotlib", "scipy", "trimesh", "typer", "pydantic", "rich", "llvmlite"}


def _python(code: str, *args: str, cwd: Path, env: dict | None = None) -> str:
    env = {**(os.environ if env is None else env), "PYTHONPATH": str(ROOT)}
    run = subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, capture_output=True, text=True, env=env)
    assert run.returncode == 0, run.stderr
    return run.stdout.strip().splitlines()[-1]


def _modules_after(args: list[str], cwd: Path) -> set[str]:
    """The modules (and their top-level packages) a fresh interpreter holds after one command."""
    code = ("import json, sys\nfrom usdrig.cli import main\ntry:\n    main(sys.argv[1:])\nexcept SystemExit as e:\n"
            "    assert not e.code, e.code\nprint(json.dumps(sorted(set(sys.modules) | {m.split('.')[0] for m in sys.modules})))")
    return set(json.loads(_python(code, *args, cwd=cwd)))


def test_build_imports_only_what_it_needs(default_rigs, tmp_path):
    modules = _modules_after(["build", str(default_rigs["biped"] / "w.usda"), "-o", str(tmp_path / "rig.usda")],
                             tmp_path)
    assert {"pxr", "numpy", "usdrig"} <= modules
    assert not modules & HEAVY, sorted(modules & HEAVY)
    assert (tmp_path / "rig.usda").exists()


def test_bake_imports_no_plotting_meshing_or_cli_framework(default_rigs, tmp_path):
    shot = tmp_path / "shot.usda"
    shot.write_text(f'#usda 1.0\n(\n    subLayers = [@{default_rigs["biped"] / "rig.usda"}@]\n'
                    "    startTimeCode = 1\n    endTimeCode = 3\n)\n")
    args = ["bake", str(shot), "-o", str(tmp_path / "a.usda"), "--quiet"]
    _modules_after(args, tmp_path)  # compiles the kernels where the cache is cold
    modules = _modules_after(args, tmp_path)
    assert "numba" in modules
    unwanted = HEAVY - {"numba", "llvmlite"}
    assert not modules & unwanted, sorted(modules & unwanted)
    # the kernels came from the cache without numba's context refresh (its numpy support)
    assert "numba.np.arraymath" not in modules


def test_scipy_and_numba_linear_algebra_still_work_after_the_evaluator_loads(tmp_path):
    """The evaluator imports numba with scipy out of reach and loads its kernels without
    numba's context refresh; afterwards scipy imports, and numba code that calls BLAS
    (np.dot) compiles and is right."""
    code = """
import json, sys
import numpy as np
import usdrig.solve
from usdrig.solve.vm import decompose_into
t, q, s = np.empty((1, 1, 3)), np.empty((1, 1, 4)), np.empty((1, 1))
decompose_into(np.eye(4)[None, None] * 2, t, q, s)  # a kernel from the cache
assert "scipy" not in sys.modules and abs(s[0, 0] - 2) < 1e-12
import scipy.linalg
from numba import njit
dot = njit(lambda a, b: np.dot(a, b))
a, b = np.arange(6.0).reshape(2, 3), np.arange(12.0).reshape(3, 4)
print(json.dumps([float(np.abs(dot(a, b) - a @ b).max()), float(scipy.linalg.det(np.eye(3) * 2))]))
"""
    error, det = json.loads(_python(code, cwd=tmp_path))
    assert error == 0.0 and abs(det - 8.0) < 1e-12


def test_one_openblas_thread_unless_the_user_says(default_rigs, tmp_path):
    """numpy starts OpenBLAS's thread pool when it loads; a command asks for one thread (its
    algebra is 4x4 matrices, or bind's factorisations in its own threads), and a user's own
    setting wins."""
    code = """
import json, os, sys
import usdrig.cli as cli
assert "numpy" not in sys.modules
{call}
import numpy
print(json.dumps(os.environ.get("OPENBLAS_NUM_THREADS")))
"""
    build = f"cli.main(['build', {str(default_rigs['biped'] / 'w.usda')!r}, '-o', {str(tmp_path / 'rig.usda')!r}])"
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    assert json.loads(_python(code.format(call=build), cwd=tmp_path, env=env)) == "1"
    assert json.loads(_python(code.format(call="cli._blas_threads()"), cwd=tmp_path, env=env)) == "1"
    assert json.loads(_python(code.format(call=build), cwd=tmp_path, env={**env, "OPENBLAS_NUM_THREADS": "3"})) == "3"


def test_bind_as_a_whole_process_ends_without_teardown_but_main_called_returns(default_rigs, tmp_path):
    """`usdrig bind` (console script, python -m) ends its process as soon as its files are
    written and its line printed (no atexit handler runs); a bind that fails exits as
    before, and main([...]) called by a caller's own code returns to it."""
    code = """
import atexit, sys
atexit.register(lambda: print("teardown", flush=True))
from usdrig.cli import main
if sys.argv[1] == "call":
    main(sys.argv[2:])
    print("returned")
else:
    main()
"""
    rig = default_rigs["quadruped"] / "rig.usda"
    mesh = ROOT / "tests" / "data" / "fox_body.usda"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}

    def run(*args):
        return subprocess.run([sys.executable, "-c", code, *map(str, args)], cwd=tmp_path, capture_output=True,
                              text=True, env=env)

    whole = run("bind", rig, "--mesh", mesh, "-o", tmp_path / "a.usda", "--quiet")
    assert whole.returncode == 0, whole.stderr
    assert whole.stdout.startswith("wrote ") and "teardown" not in whole.stdout, whole.stdout
    assert (tmp_path / "a.usda").is_file() and list(tmp_path.glob("a.binding.*.usda"))
    failed = run("bind", rig, "--mesh", tmp_path / "missing.usda", "-o", tmp_path / "b.usda")
    assert failed.returncode == 2 and "teardown" in failed.stdout and failed.stderr.startswith("usdrig: error:")
    called = run("call", "bind", rig, "--mesh", mesh, "-o", tmp_path / "c.usda", "--quiet")
    assert called.returncode == 0, called.stderr
    assert called.stdout.splitlines()[-2:] == ["returned", "teardown"], called.stdout
    other = run("build", default_rigs["quadruped"] / "w.usda", "-o", tmp_path / "rig.usda")
    assert other.returncode == 0 and other.stdout.rstrip().endswith("teardown"), other.stdout
    # identical output either way (the files were complete before the process ended)
    assert (tmp_path / "a.usda").read_text().replace("a.binding", "c.binding") == \
        (tmp_path / "c.usda").read_text()
    assert next(tmp_path.glob("a.binding.*.usda")).read_bytes() == next(tmp_path.glob("c.binding.*.usda")).read_bytes()
