"""usdrig batch: a 40-job manifest on the local pool, on a Dask cluster and as an OpenJD
template, each writing the bytes the single commands write; failures contained;
up-to-date checks; the several-inputs forms of bake and build.

One module fixture makes the files once: four characters from both templates at four
heights, fitted to the shared meshes (scaled to the height: a referencing layer with a
scale op), six shots of 100 frames over each, and the reference outputs of every job
from the single commands run in that folder. Each executor then runs the same manifest in
a copy of the inputs, and every output file must match the reference byte for byte.
"""
from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom

from conftest import data_file
from usdrig.cli import main

REPO = Path(__file__).resolve().parent.parent
FITS = Path(__file__).resolve().parent / "fits"
INPUTS = ("chars", "meshes", "shots")
OUTPUTS = ("rigs", "reports", "anim", "characters", "pics")
SHOTS = 6
# name: (init options, its height, the mesh and fit, the mesh's height when fitted)
CHARACTERS = {
    "hero": (["--biped"], 1.507, "cesiumman", 1.507),
    "tall": (["--biped"], 1.9, "cesiumman", 1.507),
    "fox": (["--quadruped", "--meters-per-unit", "0.01"], 0.6, "fox", 0.6),
    "pup": (["--quadruped", "--meters-per-unit", "0.01"], 0.45, "fox", 0.6),
}
RENDERED = ("hero", "tall", "fox")


def _toml(jobs: list[dict]) -> str:
    """TOML of the job tables (JSON's strings, numbers and arrays are TOML's too)."""
    return "".join("[[jobs]]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in job.items()) + "\n" for job in jobs)


def jobs() -> list[dict]:
    """4 builds, 4 validates, 24 bakes, 4 binds, 3 renders and one bake of a broken shot: 40."""
    out = []
    for name in CHARACTERS:
        rig = f"rigs/{name}.usda"
        out.append({"kind": "build", "input": f"chars/{name}.widgets.usda", "output": rig})
        out.append({"kind": "validate", "input": rig, "output": f"reports/{name}.json"})
        for k in range(SHOTS):
            out.append({"kind": "bake", "input": f"shots/{name}_{k}.usda", "output": f"anim/{name}_{k}.anim.usda",
                        "after": [rig], **({"start": 1, "end": 100} if k % 2 else {})})
        out.append({"kind": "bind", "input": rig, "mesh": f"meshes/{name}.usda", "output": f"characters/{name}.usda",
                    "max_influences": 4})
        if name in RENDERED:
            out.append({"kind": "render", "input": rig, "output": f"pics/{name}.png", "size": "320x240",
                        "mesh": f"meshes/{name}.usda"})
    out.insert(20, {"kind": "bake", "input": "shots/broken.usda", "output": "anim/broken.anim.usda"})
    return out


def single_commands(job: dict) -> list[str]:
    """The `usdrig` command line that writes what the job writes (validate: its stdout)."""
    kind, src, out = job["kind"], job["input"], job["output"]
    if kind == "build":
        return ["build", src, "-o", out]
    if kind == "validate":
        return ["validate", src, "--format", "json"]
    if kind == "bake":
        return ["bake", src, "-o", out, "--quiet"] + sum(([f"--{k}", str(job[k])] for k in ("start", "end")
                                                          if k in job), [])
    if kind == "bind":
        return ["bind", src, "--mesh", job["mesh"], "-o", out, "--max-influences", str(job["max_influences"]),
                "--quiet"]
    return ["render", src, "-o", out, "--size", job["size"], "--mesh", job["mesh"]]


def usdrig(*args) -> tuple[int, str]:
    """`usdrig ARGS` in this process: exit code and stdout."""
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        try:
            main([str(a) for a in args])
            code = 0
        except SystemExit as exc:
            code = int(exc.code or 0)
    return code, stdout.getvalue()


@contextlib.contextmanager
def inside(folder: Path):
    before = os.getcwd()
    os.chdir(folder)
    try:
        yield
    finally:
        os.chdir(before)


def _characters(folder: Path) -> None:
    """Widget layers fitted to the meshes, and each mesh scaled to its character's height."""
    for name, (options, height, mesh, fitted) in CHARACTERS.items():
        widgets = folder / "chars" / f"{name}.widgets.usda"
        scale = height / fitted
        fit = {w: [c * scale for c in p] for w, p in json.loads((FITS / f"{mesh}.json").read_text()).items()}
        (folder / f"{name}.fit.json").write_text(json.dumps(fit))
        for args in (["init", *options, "--height", height, "-o", widgets],
                     ["widgets", "set", widgets, "--from-json", folder / f"{name}.fit.json"]):
            assert usdrig(*args)[0] == 0
        layer = Sdf.Layer.CreateNew(str(folder / "meshes" / f"{name}.usda"))
        stage = Usd.Stage.Open(layer)
        body = UsdGeom.Xform.Define(stage, "/Body")
        body.GetPrim().GetReferences().AddReference(str(data_file(f"{mesh}_body.usda")))
        body.AddScaleOp().Set(Gf.Vec3f(scale))
        UsdGeom.SetStageMetersPerUnit(stage, 0.01 if mesh == "fox" else 1.0)
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
        stage.SetDefaultPrim(body.GetPrim())
        layer.Save()


def _shots(folder: Path) -> None:
    """Six shots of 100 frames over each rig: every rotation control keyed at 1, 50 and 100."""
    for name in CHARACTERS:
        for k in range(SHOTS):
            path = folder / "shots" / f"{name}_{k}.usda"
            layer = Sdf.Layer.CreateNew(str(path))
            layer.subLayerPaths.append(f"../rigs/{name}.usda")
            layer.startTimeCode, layer.endTimeCode = 1, 100
            layer.Save()
            stage = Usd.Stage.Open(str(path))
            amplitude = 4.0 + 3.0 * k
            for prim in stage.Traverse():
                if "UsdrigControlAPI" not in prim.GetAppliedSchemas():
                    continue
                for op in UsdGeom.Xformable(prim).GetOrderedXformOps():
                    if op.GetOpType().name.startswith("TypeRotate") and not op.IsInverseOp():
                        for t in (1.0, 50.0, 100.0):
                            op.Set(Gf.Vec3f(amplitude * np.sin(t / 17.0), 0.5 * amplitude * np.cos(t / 23.0), 0.0),
                                   t)
            stage.GetRootLayer().Save()
    (folder / "shots" / "broken.usda").write_text("#usda 1.0\n(\n    subLayers = [@../rigs/hero.usda@\n")


def _files(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for top in OUTPUTS for p in sorted((folder / top).rglob("*")) if p.is_file()}


def _copy_inputs(source: Path, target: Path) -> Path:
    for top in INPUTS:
        shutil.copytree(source / top, target / top, symlinks=True)
    shutil.copy2(source / "jobs.toml", target / "jobs.toml")
    return target


@pytest.fixture(scope="module")
def farm(tmp_path_factory):
    """{'root': folder, 'reference': {file: bytes}, 'pool': folder the local pool ran in,
    'code': its exit code, 'report': its report}."""
    root = tmp_path_factory.mktemp("batch")
    ref = root / "reference"
    for top in INPUTS:
        (ref / top).mkdir(parents=True)
    _characters(ref)
    manifest = jobs()
    (ref / "jobs.toml").write_text(_toml(manifest))
    with inside(ref):
        for job in manifest:  # the builds first: the shots are keyed over the rigs
            if job["kind"] == "build":
                assert usdrig(*single_commands(job))[0] == 0
        _shots(ref)
        for job in manifest:
            if job["kind"] == "validate":
                code, text = usdrig(*single_commands(job))
                Path(job["output"]).parent.mkdir(exist_ok=True)
                Path(job["output"]).write_text(text)
            elif job["kind"] != "build" and "broken" not in job["input"]:
                assert usdrig(*single_commands(job))[0] == 0, job
    pool = _copy_inputs(ref, root / "pool")
    code, out = usdrig("batch", pool / "jobs.toml", "--report", pool / "report.json")
    return {"root": root, "reference": _files(ref), "pool": pool, "code": code, "out": out,
            "report": json.loads((pool / "report.json").read_text())}


def test_manifest_has_forty_jobs_of_every_kind():
    kinds = [job["kind"] for job in jobs()]
    assert len(kinds) == 40
    assert {k: kinds.count(k) for k in set(kinds)} == {"build": 4, "validate": 4, "bake": 25, "bind": 4, "render": 3}


def test_local_pool_writes_the_single_commands_bytes(farm):
    reference = farm["reference"]
    assert len([f for f in reference if f.startswith("anim/")]) == 4 * SHOTS
    assert _files(farm["pool"]) == reference  # every output, and no other file in those folders


def test_broken_job_fails_alone_with_its_error(farm):
    report = farm["report"]
    assert farm["code"] == 1
    assert report["counts"] == {"ok": 39, "failed": 1, "skipped": 0, "up-to-date": 0} and not report["ok"]
    failed = [j for j in report["jobs"] if j["status"] != "ok"]
    assert [j["name"] for j in failed] == ["anim/broken.anim.usda"]
    assert failed[0]["exit_code"] == 2 and failed[0]["outputs"] == []
    assert "shots/broken.usda: not a readable USD layer" in failed[0]["error"]
    assert "\n" not in failed[0]["error"]
    assert not (farm["pool"] / "anim" / "broken.anim.usda").exists()
    ok = {j["name"]: j for j in report["jobs"] if j["status"] == "ok"}
    assert ok["rigs/hero.usda"]["outputs"][0] == "rigs/hero.usda" and len(ok["rigs/hero.usda"]["outputs"]) == 4
    assert ok["anim/hero_0.anim.usda"]["after"] == ["rigs/hero.usda"]
    assert ok["reports/hero.json"]["after"] == ["rigs/hero.usda"]  # found by path: it reads the rig
    assert all(j["seconds"] > 0 for j in ok.values())
    assert "batch: 39 ok, 1 failed, 0 skipped, 0 up to date" in farm["out"]


def _would_run(manifest: Path, *options) -> set[str]:
    """The outputs `--dry-run` says would be written (the jobs not marked up to date)."""
    code, out = usdrig("batch", manifest, "--dry-run", *options)
    assert code == 0
    return {line.split(" -> ")[1].split()[0] for line in out.splitlines() if not line.endswith("(up to date)")}


def test_rerun_skips_up_to_date_jobs_and_redoes_what_a_change_touches(farm, tmp_path):
    pool = farm["pool"]
    manifest = pool / "jobs.toml"
    before = {p: p.stat().st_mtime_ns for top in OUTPUTS for p in (pool / top).iterdir()}
    assert _would_run(manifest) == {"anim/broken.anim.usda"}
    code, _ = usdrig("batch", manifest, "--report", tmp_path / "again.json")
    report = json.loads((tmp_path / "again.json").read_text())
    assert code == 1 and report["counts"] == {"ok": 0, "failed": 1, "skipped": 0, "up-to-date": 39}
    assert {p: p.stat().st_mtime_ns for p in before} == before  # nothing rewritten
    # a rig's sublayer changed (by anyone): whatever reads the rig is stale, through the
    # shots' sublayers too; the build is not (its widgets are older than its root layer)
    skeleton = next((pool / "rigs").glob("pup.skeleton.*.usda"))
    os.utime(skeleton)
    assert _would_run(manifest) == {"anim/broken.anim.usda", "reports/pup.json", "characters/pup.usda"} | {
        f"anim/pup_{k}.anim.usda" for k in range(SHOTS)}
    os.utime(pool / "chars" / "pup.widgets.usda")  # the widgets: the build as well
    assert "rigs/pup.usda" in _would_run(manifest)
    assert len(_would_run(manifest, "--force")) == 40
    os.utime(skeleton, ns=(skeleton.stat().st_atime_ns, before[pool / "rigs" / "pup.usda"] - 1))
    os.utime(pool / "chars" / "pup.widgets.usda", ns=(0, 0))
    os.utime(pool / "shots" / "fox_3.usda")  # one shot edited: its bake runs again, here, same bytes
    code, _ = usdrig("batch", manifest, "--report", tmp_path / "edited.json")
    report = json.loads((tmp_path / "edited.json").read_text())
    assert [j["name"] for j in report["jobs"] if j["status"] == "ok"] == ["anim/fox_3.anim.usda"]
    assert _files(pool) == farm["reference"]


def test_dask_cluster_writes_the_same_bytes(farm):
    import distributed  # in the test extras: never skipped
    folder = _copy_inputs(farm["pool"], farm["root"] / "dask")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        code, out = usdrig("batch", folder / "jobs.toml", "--scheduler", cluster.scheduler_address,
                           "--report", folder / "report.json")
    report = json.loads((folder / "report.json").read_text())
    assert code == 1 and report["counts"]["ok"] == 39 and report["executor"].startswith("Dask")
    assert _files(folder) == farm["reference"]


def test_openjd_template_validates_and_a_task_writes_the_pool_bytes(farm):
    import openjd.model as model  # openjd-model and openjd-cli are in the test extras
    import yaml
    folder = _copy_inputs(farm["pool"], farm["root"] / "openjd")
    assert usdrig("batch", folder / "jobs.toml", "--emit-openjd", folder / "job.yaml")[0] == 0
    template = model.decode_job_template(template=yaml.safe_load((folder / "job.yaml").read_text()))
    steps = {s.name: s for s in template.steps}
    assert set(steps) == {"build", "validate", "bake", "bind", "render"}
    assert {d.dependsOn for d in steps["bake"].dependencies} == {"build"}
    job = model.create_job(job_template=template, job_parameter_values=model.preprocess_job_parameters(
        job_template=template, job_parameter_values={}, environment_templates=[],
        job_template_dir=folder, current_working_dir=folder), environment_templates=[])
    tasks = {s.name: [int(t["Job"].value) for t in model.StepParameterSpaceIterator(space=s.parameterSpace)]
             for s in job.steps}
    manifest = jobs()
    assert sorted(sum(tasks.values(), [])) == list(range(40))  # one task per job, in the step of its kind
    assert all(manifest[i]["kind"] == step for step, indices in tasks.items() for i in indices)
    index = next(i for i, j in enumerate(manifest) if j["output"] == "rigs/tall.usda")
    bin_dir = Path(sys.executable).parent
    env = {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}",
           "PYTHONPATH": os.pathsep.join([str(REPO)] + [p for p in [os.environ.get("PYTHONPATH")] if p])}
    openjd = shutil.which("openjd", path=env["PATH"])
    assert openjd, "openjd-cli is in the test extras"
    run = subprocess.run([openjd, "run", str(folder / "job.yaml"), "--step", "build", "--task-param", f"Job={index}"],
                         capture_output=True, text=True, env=env, cwd=folder, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    written = _files(folder)
    assert written and all(f.startswith("rigs/tall.") for f in written)
    assert written == {f: b for f, b in farm["reference"].items() if f.startswith("rigs/tall.")}


def test_export_jobs_write_the_export_commands_bytes(farm, tmp_path):
    """The bound characters and their bakes to glTF (a .glb, and a .gltf with its .bin),
    each job after the bind and the bakes it reads (found by path), as `usdrig export` writes."""
    pool = farm["pool"]
    entries = [{"kind": "export", "input": str(pool / "characters/hero.usda"), "output": "hero.glb",
                "anims": [str(pool / "anim/hero_0.anim.usda"), str(pool / "anim/hero_1.anim.usda")],
                "naming": "unreal"},
               {"kind": "export", "input": str(pool / "characters/fox.usda"), "output": "fox.gltf",
                "anims": [str(pool / "anim/fox_2.anim.usda")], "merge_twist": True, "max_influences": 8}]
    (tmp_path / "jobs.json").write_text(json.dumps({"jobs": entries}))
    code, out = usdrig("batch", tmp_path / "jobs.json", "--workers", 2, "--quiet")
    assert code == 0 and out.startswith("batch: 2 ok, 0 failed"), out
    single = tmp_path / "single"
    assert usdrig("export", pool / "characters/hero.usda", "--anim", pool / "anim/hero_0.anim.usda",
                  "--anim", pool / "anim/hero_1.anim.usda", "--naming", "unreal", "-o", single / "hero.glb")[0] == 0
    assert usdrig("export", pool / "characters/fox.usda", "--anim", pool / "anim/fox_2.anim.usda", "--merge-twist",
                  "--max-influences", 8, "-o", single / "fox.gltf")[0] == 0
    written = sorted(p.name for p in single.iterdir())
    assert written == ["fox.bin", "fox.gltf", "hero.glb"]
    assert all((tmp_path / name).read_bytes() == (single / name).read_bytes() for name in written)
    assert len(json.loads((single / "fox.gltf").read_text())["animations"]) == 1
    # a manifest of the pool's jobs and these: each export runs after its bind and bakes
    from usdrig.batch import graph, manifest as manifests

    whole = jobs() + [{**e, "input": e["input"].replace(f"{pool}/", ""), "output": f"glb/{e['output']}",
                       "anims": [a.replace(f"{pool}/", "") for a in e["anims"]]} for e in entries]
    (tmp_path / "whole.json").write_text(json.dumps({"jobs": whole}))
    plan = graph.plan(manifests.read(tmp_path / "whole.json"), "whole.json")
    names = [[plan.jobs[n].name for n in plan.needs[i]] for i in (len(whole) - 2, len(whole) - 1)]
    assert names == [["anim/hero_0.anim.usda", "anim/hero_1.anim.usda", "characters/hero.usda"],
                     ["anim/fox_2.anim.usda", "characters/fox.usda"]]


def test_bake_and_build_take_several_inputs_into_a_folder(farm):
    pool, reference = farm["pool"], farm["reference"]
    with inside(pool):
        code, out = usdrig("bake", "shots/hero_0.usda", "shots/fox_1.usda", "-o", "anim2/", "--start", "1",
                           "--end", "100")
        assert code == 0 and out.startswith("usdrig bake: 2 ok, 0 failed")
        code, out = usdrig("build", "chars/tall.widgets.usda", "-o", "rigs2/")  # one input, a folder: tall.usda
        assert code == 0, out
    assert (pool / "anim2" / "hero_0.anim.usda").read_bytes() == reference["anim/hero_0.anim.usda"]
    assert (pool / "anim2" / "fox_1.anim.usda").read_bytes() == reference["anim/fox_1.anim.usda"]
    assert {p.name for p in (pool / "rigs2").iterdir()} == {f.split("/")[1] for f in reference
                                                            if f.startswith("rigs/tall.")}
    assert all((pool / "rigs2" / f.split("/")[1]).read_bytes() == b for f, b in reference.items()
               if f.startswith("rigs/tall."))


def test_several_inputs_need_a_folder_output(cli, farm):
    with inside(farm["pool"]):
        result = cli("bake", "shots/hero_0.usda", "shots/hero_1.usda", "-o", "one.anim.usda")
    assert result.code == 2 and result.out == ""
    assert result.err == "usdrig: error: bake: several inputs are written into a folder: give -o FOLDER/, " \
                         "not 'one.anim.usda'\n"
    assert not (farm["pool"] / "one.anim.usda").exists()


def test_one_job_alone_exits_with_its_own_code(cli, farm):
    manifest = farm["pool"] / "jobs.toml"
    result = cli("batch", manifest, "--job", "rigs/hero.usda")
    assert result.code == 0 and result.out.startswith("batch: 0 ok, 0 failed, 0 skipped, 1 up to date")
    result = cli("batch", manifest, "--job", "anim/broken.anim.usda")
    assert result.code == 2 and "shots/broken.usda: not a readable USD layer" in result.err
    assert len(result.err.splitlines()) == 1
    result = cli("batch", manifest, "--job", "99")
    assert result.code == 2 and result.err.endswith("jobs.toml: no job at position '99'\n")


@pytest.mark.parametrize("text, message", [
    ('[[jobs]]\nkind = "bake"\ninput = "a.usda"\n', "jobs[0]: a bake job needs 'output'"),
    ('[[jobs]]\nkind = "cook"\ninput = "a.usda"\n', "jobs[0]: 'kind' must be one of build, validate, bake"),
    ('[[jobs]]\nkind = "bake"\ninput = "a.usda"\noutput = "b.usda"\nstrat = 1\n',
     "jobs[0]: unknown key(s) strat for a bake job (keys: kind, name, input, output, after, start, end, step"),
    ('[[jobs]]\nkind = "bake"\ninput = "a.usda"\noutput = "b.usda"\nstep = "fast"\n',
     "jobs[0]: step must be a number, not 'fast'"),
    ('[[jobs]]\nkind = "bake"\ninput = "a.usda"\noutput = "b.usda"\nstep = nan\n',
     "jobs[0]: step must be a finite number, not nan"),
    ('[[jobs]]\nkind = "bind"\ninput = "rig.usda"\noutput = "c.usda"\n', "jobs[0]: a bind job needs 'mesh'"),
    ('[[jobs]]\nkind = "build"\ninput = "w.usda"\noutput = "rig.usda"\n\n'
     '[[jobs]]\nkind = "build"\ninput = "v.usda"\noutput = "./rig.usda"\n', "jobs[1]: jobs[0] writes ./rig.usda too"),
    ('[[jobs]]\nkind = "build"\ninput = "w.usda"\noutput = "w.usda"\n',
     "jobs[0]: the output w.usda is the job's own input"),
    ('[[jobs]]\nkind = "validate"\ninput = "r.usda"\nafter = ["nothing"]\n', "jobs[0]: 'after' names no job: 'nothing'"),
    ('[[jobs]]\nkind = "validate"\nname = "42"\ninput = "r.usda"\n', "jobs[0]: a job name may not be a number"),
    ('[[jobs]]\nkind = "bake"\ninput = "a.anim.usda"\noutput = "b.anim.usda"\n\n'
     '[[jobs]]\nkind = "bake"\ninput = "b.anim.usda"\noutput = "a.anim.usda"\n',
     "the jobs wait for one another in a cycle: 'b.anim.usda' -> 'a.anim.usda' -> 'b.anim.usda'"),
    ('jobs = []\n', "the manifest needs a non-empty 'jobs' list"),
    ('[[jobs]\n', "not valid TOML"),
    ('[defaults.cook]\nstep = 1\n[[jobs]]\nkind = "bake"\n', "'defaults' must map job kinds"),
    ('[[jobs]]\nkind = "export"\ninput = "c.usda"\noutput = "c.glb"\nnaming = "maya"\n',
     "jobs[0]: naming must be one of unreal, unity, mixamo, not 'maya'"),
    ('[[jobs]]\nkind = "export"\ninput = "c.usda"\noutput = "c.glb"\nmax_influences = 4.0\n',
     "jobs[0]: max_influences must be one of 4, 8, not 4.0"),
    ('[[jobs]]\nkind = "export"\ninput = "c.usda"\noutput = "c.glb"\nanims = "s.anim.usda"\n',
     "jobs[0]: anims must be a non-empty list of strings"),
])
def test_bad_manifests_are_one_line_errors_and_run_nothing(cli, tmp_path, text, message):
    manifest = tmp_path / "jobs.toml"
    manifest.write_text(text)
    result = cli("batch", manifest, "--report", tmp_path / "report.json")
    assert result.code == 2 and result.out == ""
    assert result.err.startswith(f"usdrig: error: {manifest}") and message in result.err, result.err
    assert len(result.err.splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["jobs.toml"]


def test_json_and_toml_manifests_are_the_same_jobs(tmp_path):
    from usdrig.batch import manifest

    entries = [{"kind": "build", "input": "w.usda", "output": "rigs/a.usda", "keep_asymmetry": True},
               {"kind": "bake", "input": "s.usda", "output": "a.anim.usda", "after": ["rigs/a.usda"], "end": 24}]
    (tmp_path / "jobs.json").write_text(json.dumps({"defaults": {"bake": {"step": 0.5}}, "jobs": entries}))
    (tmp_path / "jobs.toml").write_text("[defaults.bake]\nstep = 0.5\n\n" + _toml(entries))
    from_json, from_toml = manifest.read(tmp_path / "jobs.json"), manifest.read(tmp_path / "jobs.toml")
    assert from_json == from_toml
    bake = from_json[1]
    assert bake.options == {"start": None, "end": 24, "step": 0.5, "sublayer": True}
    assert bake.input == tmp_path / "s.usda" and bake.output == tmp_path / "a.anim.usda"  # beside the manifest


def test_a_failure_skips_what_runs_after_it_and_nothing_else(tmp_path):
    from usdrig.batch import graph, manifest, runner
    from usdrig.batch.executors import InProcess
    from usdrig.widgets import init

    init(tmp_path / "good.usda", "quadruped")
    (tmp_path / "bad.usda").write_text("#usda 1.0\ndef Xform \"Nothing\" {}\n")
    entries = [{"kind": "build", "input": "bad.usda", "output": "bad_rig.usda"},
               {"kind": "validate", "input": "bad_rig.usda"},
               {"kind": "bake", "input": "shot.usda", "output": "shot.anim.usda", "after": ["validate bad_rig.usda"]},
               {"kind": "build", "input": "good.usda", "output": "good_rig.usda"}]
    (tmp_path / "jobs.json").write_text(json.dumps({"jobs": entries}))
    plan = graph.plan(manifest.read(tmp_path / "jobs.json"), "jobs.json")
    assert plan.needs == [(), (0,), (1,), ()]
    outcomes = runner.run(plan, InProcess(), [True] * 4, lambda done, failed: None)
    assert [outcomes[i]["status"] for i in range(4)] == ["failed", "skipped", "skipped", "ok"]
    assert outcomes[0]["exit_code"] == 2 and "bad.usda" in outcomes[0]["error"]
    assert outcomes[1]["error"] == "not run: it runs after 'bad_rig.usda', which failed"
    assert outcomes[2]["error"] == "not run: it runs after 'validate bad_rig.usda', which was skipped"
    assert (tmp_path / "good_rig.usda").is_file() and not (tmp_path / "bad_rig.usda").exists()


def test_openjd_splits_kinds_that_wait_on_each_other_by_depth(tmp_path):
    """render (widgets) -> build -> render (rig): one step per kind would be a cycle."""
    import openjd.model as model

    from usdrig.batch import graph, manifest
    from usdrig.batch.openjd import template

    entries = [{"kind": "render", "input": "w.usda", "output": "w.png"},
               {"kind": "build", "input": "w.usda", "output": "rig.usda", "after": ["w.png"]},
               {"kind": "render", "input": "rig.usda", "output": "rig.png"}]
    (tmp_path / "jobs.json").write_text(json.dumps({"jobs": entries}))
    plan = graph.plan(manifest.read(tmp_path / "jobs.json"), "jobs.json")
    data = template(plan, tmp_path / "jobs.json", tmp_path / "job.yaml")
    decoded = model.decode_job_template(template=data)
    assert [(s.name, [d.dependsOn for d in s.dependencies or []]) for s in decoded.steps] == [
        ("render-1", []), ("build-2", ["render-1"]), ("render-3", ["build-2"])]


def _concatenate(job):
    """A test kind: its input and its parts, one after another."""
    from usdrig.atomic import AtomicWriter

    with AtomicWriter(protected=job.reads()) as writer:
        writer.add_bytes(job.output, b"".join(p.read_bytes() for p in job.reads()))
    return [job.output], None


def test_a_new_kind_is_one_registry_entry_with_list_path_options(tmp_path, monkeypatch):
    """Files named in a list option are inputs too: a job writing one runs first, and a
    change to one makes the job stale."""
    from usdrig.batch import command, kinds

    monkeypatch.setitem(kinds.KINDS, "concatenate", kinds.Kind(_concatenate, {
        "parts": kinds.Option(kinds._texts, path=True)}))
    for name in "abc":
        (tmp_path / f"{name}.txt").write_text(name)
    entries = [{"kind": "concatenate", "input": "a.txt", "parts": ["out/bc.txt", "c.txt"], "output": "out/all.txt"},
               {"kind": "concatenate", "input": "b.txt", "parts": ["c.txt"], "output": "out/bc.txt"}]
    (tmp_path / "jobs.json").write_text(json.dumps({"jobs": entries}))
    monkeypatch.setattr(command, "cores", lambda: 1)  # this process: the test kind exists only here
    result = command.batch(tmp_path / "jobs.json")
    assert result.code == 0 and (tmp_path / "out" / "all.txt").read_text() == "abcc"
    assert command.batch(tmp_path / "jobs.json", dry_run=True).out[-1].endswith("(up to date)")
    os.utime(tmp_path / "c.txt")
    assert not any(line.endswith("(up to date)") for line in command.batch(tmp_path / "jobs.json", dry_run=True).out)
