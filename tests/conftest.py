"""Shared fixtures: run the CLI in-process, and build default rigs once per session."""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import usdrig  # noqa: F401  (registers the schema before any stage opens)
from pxr import Usd, UsdSkel
from usdrig.cli import main

M = np.diag([-1.0, 1.0, 1.0])


class Result:
    def __init__(self, code: int, out: str, err: str):
        self.code, self.out, self.err = code, out, err


@pytest.fixture
def cli(capsys):
    """Run `usdrig ARGS...` in-process; returns exit code and captured output."""

    def run(*args) -> Result:
        capsys.readouterr()
        try:
            main([str(a) for a in args])
            code = 0
        except SystemExit as exc:
            code = int(exc.code or 0)
        captured = capsys.readouterr()
        return Result(code, captured.out, captured.err)

    return run


def run_ok(cli, *args) -> Result:
    result = cli(*args)
    assert result.code == 0, result.err
    return result


@pytest.fixture(scope="session")
def default_rigs(tmp_path_factory):
    """{plan: folder} with w.usda, w.template.usda and rig*.usda built from the defaults."""
    from usdrig.build import build
    from usdrig.widgets import init

    out = {}
    for plan in ("biped", "quadruped"):
        folder = tmp_path_factory.mktemp(plan)
        init(folder / "w.usda", plan)
        build(folder / "w.usda", folder / "rig.usda")
        out[plan] = folder
    return out


@pytest.fixture
def fresh(tmp_path, default_rigs):
    """A copy of a default widget folder to edit: fresh('biped') -> folder."""

    def copy(plan: str) -> Path:
        target = tmp_path / plan
        shutil.rmtree(target, ignore_errors=True)  # property tests call it once per example
        shutil.copytree(default_rigs[plan], target)
        for rig in target.glob("rig*.usda"):
            rig.unlink()
        return target

    return copy


@pytest.fixture
def biped(default_rigs):
    """The default biped rig, posed on its session layer by the test."""
    from rigtools import Posed

    return Posed(default_rigs["biped"] / "rig.usda")


@pytest.fixture
def quadruped(default_rigs):
    from rigtools import Posed

    return Posed(default_rigs["quadruped"] / "rig.usda")


DATA = Path(__file__).resolve().parent / "data"


def outside_tool(get):
    """An outside tool from tests/externals.py (get: externals.bpy_python, gltf_validator):
    skipped (one line) only where it cannot be had, never in CI."""
    import os

    import externals

    try:
        return get()
    except externals.Unavailable as exc:
        if os.environ.get("CI"):
            pytest.fail(f"CI must have it: {exc}")
        pytest.skip(str(exc))


def data_file(name: str) -> Path:
    """A file of the repository's test data (tests/data: the character meshes and the
    artists' rigs, with their licences); a missing file is an error, never a skip."""
    path = DATA / name
    if not path.is_file():
        raise FileNotFoundError(f"{path}: test data missing from the checkout")
    return path


def skeleton_of(path: Path):
    stage = Usd.Stage.Open(str(path))
    skel = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    return stage, skel


def world_joints(path: Path) -> tuple[list[str], np.ndarray]:
    """Joint tokens and rest world matrices (n, 4, 4) through UsdSkel's own composition."""
    stage, skel = skeleton_of(path)
    query = UsdSkel.Cache().GetSkelQuery(skel)
    xforms = query.ComputeJointWorldTransforms(UsdSkel.Cache() and _xform_cache(), atRest=True)
    return [str(t) for t in query.GetJointOrder()], np.array([np.array(m) for m in xforms])


def _xform_cache():
    from pxr import UsdGeom

    return UsdGeom.XformCache(Usd.TimeCode.Default())


def leaf(token: str) -> str:
    return token.rsplit("/", 1)[-1]


def widget_positions(folder: Path, name: str = "w.usda") -> dict[str, np.ndarray]:
    from usdrig import widgets

    return {w["name"]: np.array(w["position"]) for w in widgets.listing(folder / name)}
