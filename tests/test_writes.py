"""How outputs are written: modes, one commit per command, faults, signals, links, names.

What must hold (issue 18): outputs are 0666 & ~umask; a build whose 2nd, 3rd or 4th layer
write or rename fails leaves the previous rig whole; concurrent builds of two inputs onto
one output end with one input's complete rig; a full disk is a one-line error with no
temporary left; SIGTERM during a 10,000-frame bake leaves the previous output; edits
through a symbolic link edit the file it points to.
"""
from __future__ import annotations

import errno
import os
import re
import shutil
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from pxr import Sdf

from conftest import run_ok, widget_positions, world_joints
from usdrig import atomic
from usdrig.layerstack import layers_of_build, stamp

README = Path(__file__).resolve().parents[1] / "README.md"
ROOT = Path(__file__).resolve().parents[1]


def files(folder: Path) -> dict[str, bytes]:
    """Every file under folder (hidden ones too), by relative path."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def hidden(folder: Path) -> list[str]:
    """Temporaries, backups and lock files all start with a dot."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob(".*"))


def one_line_error(result, *expect: str) -> str:
    assert result.code == 2, (result.code, result.out, result.err)
    lines = result.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.err, result.err
    for text in expect:
        assert text in lines[0], lines[0]
    return lines[0]


def readme_shot(folder: Path, rig: str = "rig.usda") -> Path:
    block = re.search(r"```usda\n(.*?)```", README.read_text(), re.S).group(1)
    (folder / "shot.usda").write_text(block.replace("./rig.usda", f"./{rig}"))
    return folder / "shot.usda"


def box_mesh(path: Path) -> Path:
    """A closed box around the biped (a real mesh, enough for nearest-bone weights)."""
    lo, hi = (-0.6, -0.05, -0.4), (0.6, 1.95, 0.4)
    pts = [(x, y, z) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    text = "#usda 1.0\n(\n    defaultPrim = \"Box\"\n    metersPerUnit = 1\n    upAxis = \"Y\"\n)\n\n" \
           "def Mesh \"Box\"\n{\n" \
           f"    int[] faceVertexCounts = [{', '.join('4' for _ in faces)}]\n" \
           f"    int[] faceVertexIndices = [{', '.join(str(i) for f in faces for i in f)}]\n" \
           f"    point3f[] points = [{', '.join(str(p) for p in pts)}]\n}}\n"
    path.write_text(text)
    return path


def move_knee(cli, folder: Path, dz: float = 0.03) -> None:
    """Edit the widget layer in place (so a build of it differs from the default)."""
    knee = widget_positions(folder)["knee_L"]
    run_ok(cli, "widgets", "set", folder / "w.usda", "knee_L", *(str(v) for v in knee + (0, 0, dz)))


# --------------------------------------------------------------------------- modes


@pytest.mark.parametrize("umask,mode", [(0o022, 0o644), (0o077, 0o600)])
def test_every_output_gets_0666_minus_umask(tmp_path, cli, umask, mode):
    other = 0o600 if mode == 0o644 else 0o644  # what a replaced file had before
    f = tmp_path
    old = os.umask(umask)
    try:
        run_ok(cli, "init", "--biped", "-o", f / "w.usda")
        os.chmod(f / "w.usda", other)  # in-place edits replace the file: the new one follows the umask
        move_knee(cli, f)
        run_ok(cli, "widgets", "mirror", f / "w.usda")
        run_ok(cli, "widgets", "add", f / "w.usda", "tail", "--parent", "hips_C")
        run_ok(cli, "build", f / "w.usda", "-o", f / "rig.usda")
        os.chmod(f / "rig.usda", other)
        run_ok(cli, "build", f / "w.usda", "-o", f / "rig.usda")  # replacing the rig
        shot = readme_shot(f)
        run_ok(cli, "bake", shot, "-o", f / "anim.usda", "--quiet")
        run_ok(cli, "pose", "save", shot, "--time", "24", "-o", f / "pose.usda")
        run_ok(cli, "pose", "apply", f / "pose.usda", "--to", shot, "--time", "10", "-o", f / "posed.usda")
        run_ok(cli, "pose", "mirror", f / "pose.usda", "-o", f / "mirrored.usda")
        os.chmod(f / "mirrored.usda", other)
        run_ok(cli, "pose", "mirror", f / "mirrored.usda", "--flip")
        run_ok(cli, "match", shot, "--part", "leg_L", "--to", "fk", "--time", "24", "-o", f / "matched.usda")
        run_ok(cli, "render", f / "rig.usda", "-o", f / "rig.png", "--size", "160x120")
        mesh = box_mesh(f / "box.usda")
        run_ok(cli, "bind", f / "rig.usda", "--mesh", mesh, "-o", f / "character.usda", "--method", "nearest",
               "--quiet")
    finally:
        os.umask(old)
    written = sorted(p.name for p in f.iterdir() if p.name not in ("shot.usda", "box.usda"))
    assert {"w.usda", "w.template.usda", "rig.usda", "anim.usda", "pose.usda", "posed.usda", "mirrored.usda",
            "matched.usda", "rig.png", "character.usda"} <= set(written)
    assert len([n for n in written if n.startswith("rig.") and n.count(".") == 3]) == 3  # the rig's sublayers
    assert len([n for n in written if n.startswith("character.binding.")]) == 1
    modes = {name: stat.S_IMODE((f / name).stat().st_mode) for name in written}
    assert modes == {name: mode for name in written}
    assert hidden(f) == []


# --------------------------------------------------------------------------- the rig as one unit


@pytest.mark.parametrize("step", ["write", "rename"])
@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_failed_layer_write_or_rename_keeps_the_previous_rig(fresh, cli, monkeypatch, step, n):
    folder = fresh("biped")
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "rig.usda")
    tokens, before_world = world_joints(folder / "rig.usda")
    move_knee(cli, folder)
    before = files(folder)
    calls = []
    if step == "write":
        real = atomic.write_new

        def failing(path, data):
            calls.append(path)
            if len(calls) == n:
                raise OSError(errno.EIO, os.strerror(errno.EIO))
            return real(path, data)

        monkeypatch.setattr(atomic, "write_new", failing)
    else:
        real = os.replace

        def failing(src, dst, **kw):
            calls.append(dst)
            if len(calls) == n:
                raise OSError(errno.EIO, os.strerror(errno.EIO), str(src), None, str(dst))
            return real(src, dst, **kw)

        monkeypatch.setattr(os, "replace", failing)
    result = cli("build", folder / "w.usda", "-o", folder / "rig.usda")
    monkeypatch.undo()
    one_line_error(result, "cannot write", "Input/output error")
    assert files(folder) == before  # the previous rig, byte for byte; nothing new; no temporaries
    after_tokens, after_world = world_joints(folder / "rig.usda")
    assert after_tokens == tokens and abs(after_world - before_world).max() == 0.0
    run_ok(cli, "eval", folder / "rig.usda", "--time", "1")
    # ... and the build itself still works afterwards, replacing the previous one.
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "rig.usda")
    assert abs(world_joints(folder / "rig.usda")[1] - before_world).max() > 0.01
    assert hidden(folder) == []


def test_a_new_build_removes_the_previous_builds_layers_only(fresh, cli):
    folder = fresh("biped")
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "rig.usda")
    first = layers_of_build(folder / "rig.usda")
    unrelated = {p.name for p in folder.iterdir()} - {"rig.usda", *(p.name for p in first.values())}
    # What an older usdrig left (fixed names, named by the root) and an unrelated file.
    legacy = {role: folder / f"rig.{role}.usda" for role in first}
    for role, path in legacy.items():
        shutil.copy(first[role], path)
    root = Sdf.Layer.FindOrOpen(str(folder / "rig.usda"))
    root.subLayerPaths = [f"./{legacy[r].name}" for r in ("operators", "controls", "skeleton")]
    root.Save()
    orphan = folder / "rig.skeleton.0123456789ab.usda"  # a killed writer renamed it in, never switched
    orphan.write_text("#usda 1.0\n")
    keep = [folder / "rig.notes.usda", folder / "rigging.skeleton.0123456789ab.usda"]
    for path in keep:
        path.write_text("#usda 1.0\n")
    move_knee(cli, folder)
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "rig.usda")
    second = layers_of_build(folder / "rig.usda")
    assert set(second) == set(first) and all(second[r] != first[r] for r in first)
    names = sorted(p.name for p in folder.iterdir())
    assert names == sorted([*unrelated, "rig.usda", *(p.name for p in second.values()), *(p.name for p in keep)])


def test_validate_reports_a_rig_of_two_builds(fresh, cli, tmp_path):
    folder = fresh("biped")
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "rig.usda")
    other = tmp_path / "other"
    shutil.copytree(folder, other)
    move_knee(cli, other)
    run_ok(cli, "build", other / "w.usda", "-o", other / "rig.usda")
    clean = cli("validate", folder / "rig.usda", "--rules", "rig.layers", "--format", "json")
    assert clean.code == 0 and '"findings": []' in clean.out
    mine, theirs = layers_of_build(folder / "rig.usda"), layers_of_build(other / "rig.usda")
    shutil.copy(theirs["skeleton"], mine["skeleton"])  # a skeleton of the other build under this root
    mixed = cli("validate", folder / "rig.usda", "--rules", "rig.layers")
    assert mixed.code == 1
    build_mine = stamp(Sdf.Layer.OpenAsAnonymous(str(folder / "rig.usda")))[0]
    build_theirs = stamp(Sdf.Layer.OpenAsAnonymous(str(theirs["skeleton"])))[0]
    findings = [line for line in mixed.out.splitlines() if "rig.layers" in line]
    assert len(findings) == 1 and "skeleton" in findings[0]
    assert build_mine in findings[0] and build_theirs in findings[0]


def test_init_force_puts_the_template_copy_back_when_the_second_rename_fails(tmp_path, cli, monkeypatch):
    run_ok(cli, "init", "--biped", "-o", tmp_path / "w.usda")
    before = files(tmp_path)
    real, calls = os.replace, []

    def failing(src, dst, **kw):
        calls.append(dst)
        if Path(dst).name == "w.usda":
            raise OSError(errno.EIO, os.strerror(errno.EIO), str(src), None, str(dst))
        return real(src, dst, **kw)

    monkeypatch.setattr(os, "replace", failing)
    result = cli("init", "--quadruped", "-o", tmp_path / "w.usda", "--force")
    monkeypatch.undo()
    one_line_error(result, "w.usda", "cannot write")
    assert any(Path(d).name == "w.template.usda" for d in calls)  # the template copy had been replaced ...
    assert files(tmp_path) == before  # ... and is back, the biped's


# --------------------------------------------------------------------------- full disk, bad names


def test_full_disk_is_one_line_and_leaves_nothing(fresh, cli, monkeypatch, tmp_path):
    """ENOSPC injected into every kind of write (text layers, binary layers through
    Sdf.Layer.Export, PNG bytes): always runs, where a tmpfs cannot be mounted too."""
    folder = fresh("biped")
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "rig.usda")
    shot = readme_shot(folder)
    before = files(folder)

    def full(path, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(atomic, "write_new", full)
    for args, name in ((["build", folder / "w.usda", "-o", folder / "new" / "rig.usda"], "rig."),
                       (["render", folder / "rig.usda", "-o", folder / "new" / "a.png", "--size", "96x72"], "a.png")):
        one_line_error(cli(*args), name, "No space left on device")
        assert files(folder) == before and not (folder / "new").exists()
    monkeypatch.undo()
    monkeypatch.setattr(Sdf.Layer, "Export", lambda self, *a, **k: False)  # the binary and bake path
    for args, name in ((["bake", shot, "-o", folder / "anim.usda", "--quiet"], "anim.usda"),
                       (["build", folder / "w.usda", "-o", folder / "rig.usdc"], ".usdc"),
                       (["widgets", "mirror", folder / "w.usda"], "w.usda")):
        one_line_error(cli(*args), name, "cannot write USD layer")
        assert files(folder) == before


@pytest.fixture
def tmpfs(tmp_path):
    """A small real file system to fill up (root may mount one; elsewhere: skipped, with why)."""
    mount = tmp_path / "full"
    mount.mkdir()
    try:
        subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)], check=True,
                       capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.CalledProcessError, subprocess.TimeoutExpired) as exc:
        pytest.skip(f"cannot mount a tmpfs here ({getattr(exc, 'stderr', '') or exc}); "
                    "test_full_disk_is_one_line_and_leaves_nothing covers ENOSPC by injection")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True, timeout=30)


def fill(folder: Path) -> None:
    with open(folder / "filler", "wb") as out:
        try:
            while True:
                out.write(b"\0" * 65536)
                out.flush()
        except OSError as exc:
            assert exc.errno == errno.ENOSPC
    # tmpfs may leave a partial page: fill it too, byte by byte
    with open(folder / "filler2", "wb", buffering=0) as out:
        with pytest.raises(OSError):
            for _ in range(1 << 16):
                out.write(b"\0")


@pytest.mark.parametrize("command", ["build", "bake", "render", "widgets-set", "init", "pose-save"])
def test_full_filesystem_gives_one_line_and_no_temporary(default_rigs, tmpfs, tmp_path, cli, command):
    src = tmp_path / "src"
    shutil.copytree(default_rigs["biped"], src)
    shot = readme_shot(src)
    if command == "widgets-set":
        for name in ("w.usda", "w.template.usda"):
            shutil.copy(src / name, tmpfs / name)
    fill(tmpfs)
    before = files(tmpfs)
    knee = widget_positions(src)["knee_L"]
    args = {"build": (["build", src / "w.usda", "-o", tmpfs / "rig.usda"], "rig."),
            "bake": (["bake", shot, "-o", tmpfs / "anim.usda", "--quiet"], "anim.usda"),
            "render": (["render", src / "rig.usda", "-o", tmpfs / "rig.png", "--size", "400x300"], "rig.png"),
            "widgets-set": (["widgets", "set", tmpfs / "w.usda", "knee_L", *(str(v) for v in knee)], "w.usda"),
            "init": (["init", "--biped", "-o", tmpfs / "sub" / "new.usda"], "new."),
            "pose-save": (["pose", "save", shot, "--time", "24", "-o", tmpfs / "pose.usda"], "pose.usda")}[command]
    one_line_error(cli(*args[0]), args[1], "No space left on device")
    assert files(tmpfs) == before and sorted(p.name for p in tmpfs.iterdir()) == sorted(before)


@pytest.mark.parametrize("name,expect", [
    ("a" * 240 + ".usda", "longer than the file system allows"),  # the root fits, its sublayers' names do not
    ("b" * 300 + ".usda", "longer than the file system allows"),
    ("x\ny.usda", "control character"),
    ("/".join(["d" * 200] * 25) + "/rig.usda", "longer than the system allows"),
])
def test_bad_output_names_are_one_line_errors(fresh, cli, name, expect):
    folder = fresh("biped")
    before = files(folder)
    line = one_line_error(cli("build", folder / "w.usda", "-o", folder / name), expect)
    assert "\n" not in line and files(folder) == before
    assert sorted(p.name for p in folder.iterdir()) == sorted(before)


def test_a_name_of_245_bytes_works_where_it_fits(tmp_path, cli, default_rigs):
    """The temporaries' names are short, so any name the file system takes can be written."""
    shot = readme_shot(tmp_path)
    for f in default_rigs["biped"].glob("rig*.usda"):
        shutil.copy(f, tmp_path / f.name)
    out = tmp_path / ("p" * 240 + ".usda")
    run_ok(cli, "pose", "save", shot, "--time", "24", "-o", out)
    assert out.is_file() and hidden(tmp_path) == []


# --------------------------------------------------------------------------- folders, links, inputs


def test_missing_output_folders_are_created(tmp_path, cli, default_rigs):
    run_ok(cli, "init", "--biped", "-o", tmp_path / "a" / "b" / "w.usda")
    run_ok(cli, "build", tmp_path / "a" / "b" / "w.usda", "-o", tmp_path / "rigs" / "new" / "rig.usda")
    run_ok(cli, "render", tmp_path / "rigs" / "new" / "rig.usda", "-o", tmp_path / "pics" / "rig.png",
           "--size", "96x72")
    assert (tmp_path / "a" / "b" / "w.template.usda").is_file() and (tmp_path / "pics" / "rig.png").is_file()
    assert len(layers_of_build(tmp_path / "rigs" / "new" / "rig.usda")) == 3
    assert stat.S_IMODE((tmp_path / "rigs" / "new").stat().st_mode) == 0o777 & ~_umask()
    # A command that fails removes the folders it made.
    result = cli("build", tmp_path / "a" / "b" / "w.usda", "-o", tmp_path / "x" / "y" / ("z" * 250 + ".usda"))
    one_line_error(result, "longer than the file system allows")
    assert not (tmp_path / "x").exists()


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def test_widgets_set_through_a_symlink_edits_the_file_it_points_to(fresh, cli, tmp_path):
    folder = fresh("biped")
    link = folder / "link.usda"  # beside the template copy its sublayer path names
    link.symlink_to(folder / "w.usda")
    knee = widget_positions(folder)["knee_L"] + (0, 0, 0.02)
    run_ok(cli, "widgets", "set", link, "knee_L", *(str(v) for v in knee))
    assert link.is_symlink() and os.readlink(link) == str(folder / "w.usda")
    assert abs(widget_positions(folder)["knee_L"] - knee).max() < 1e-9  # the real file was edited
    assert hidden(folder) == []


def test_pose_mirror_through_links(default_rigs, cli, tmp_path):
    for f in default_rigs["biped"].glob("rig*.usda"):
        shutil.copy(f, tmp_path / f.name)
    shot = readme_shot(tmp_path)
    run_ok(cli, "pose", "save", shot, "--time", "24", "-o", tmp_path / "pose.usda")
    original = (tmp_path / "pose.usda").read_bytes()
    link = tmp_path / "link.usda"
    link.symlink_to("pose.usda")
    # -o onto a link to its own input: refused, the pose untouched.
    one_line_error(cli("pose", "mirror", tmp_path / "pose.usda", "-o", link), "link.usda", "overwrite an input")
    assert (tmp_path / "pose.usda").read_bytes() == original and link.is_symlink()
    # --flip through the link: the pose file is mirrored, the link stays.
    run_ok(cli, "pose", "mirror", link, "--flip")
    assert link.is_symlink() and (tmp_path / "pose.usda").read_bytes() != original
    run_ok(cli, "pose", "mirror", link, "--flip")
    assert (tmp_path / "pose.usda").read_bytes() == original  # mirroring twice is the identity
    # pose apply -o onto the pose file: refused.
    one_line_error(cli("pose", "apply", tmp_path / "pose.usda", "--to", shot, "--time", "3", "-o", link),
                   "overwrite an input")
    assert (tmp_path / "pose.usda").read_bytes() == original


def test_build_onto_a_symlinked_root_writes_through_it(fresh, cli, tmp_path):
    folder = fresh("biped")
    (folder / "versions").mkdir()
    link = folder / "rig.usda"
    link.symlink_to("versions/rig_v1.usda")  # dangling until the first build
    run_ok(cli, "build", folder / "w.usda", "-o", link)
    assert link.is_symlink() and (folder / "versions" / "rig_v1.usda").is_file()
    assert len(world_joints(link)[0]) == 94  # opened through the link, its sublayers beside it


# --------------------------------------------------------------------------- the lock


def test_lock_serialises_and_leaves_no_file(tmp_path):
    target = tmp_path / "rig.usda"
    order, inside = [], threading.Event()

    def hold(tag, wait=None):
        with atomic.locked(target):
            order.append(f"{tag} in")
            inside.set()
            if wait:
                time.sleep(wait)
            order.append(f"{tag} out")

    first = threading.Thread(target=hold, args=("a", 0.3))
    first.start()
    inside.wait(5)
    others = [threading.Thread(target=hold, args=(tag,)) for tag in ("b", "c")]
    for t in others:
        t.start()
    for t in [first, *others]:
        t.join(10)
    pairs = [order[i:i + 2] for i in range(0, len(order), 2)]
    assert all(p[0].split()[0] == p[1].split()[0] for p in pairs), order  # never two inside at once
    assert order[:2] == ["a in", "a out"] and len(order) == 6
    assert hidden(tmp_path) == []


def test_signal_handlers_are_restored(tmp_path):
    before = {s: signal.getsignal(s) for s in atomic.SIGNALS}
    with atomic.AtomicWriter() as writer:
        assert signal.getsignal(signal.SIGTERM) is not before[signal.SIGTERM]
        writer.add_text(tmp_path / "a.txt", "x")
    assert {s: signal.getsignal(s) for s in atomic.SIGNALS} == before
    assert (tmp_path / "a.txt").read_text() == "x"


# --------------------------------------------------------------------------- other processes


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


@pytest.mark.slow
def test_concurrent_builds_of_two_inputs_end_with_one_whole_rig(fresh, cli, tmp_path):
    a = fresh("biped")
    b = tmp_path / "b"
    shutil.copytree(a, b)
    move_knee(cli, b)
    expected = {}
    for name, folder in (("a", a), ("b", b)):  # what each input builds into, alone
        ref = tmp_path / f"ref_{name}"
        run_ok(cli, "build", folder / "w.usda", "-o", ref / "rig.usda")
        expected[name] = files(ref)
    assert expected["a"].keys() != expected["b"].keys()
    out = tmp_path / "out"
    logs = tmp_path / "logs"
    logs.mkdir()
    for round_ in range(20):
        procs = []
        for i, folder in enumerate((a, b, a, b)):
            with open(logs / f"{round_}.{i}.txt", "w") as err:  # (a pipe could fill and stall a writer)
                procs.append(subprocess.Popen([sys.executable, "-m", "usdrig", "build", str(folder / "w.usda"),
                                               "-o", str(out / "rig.usda")], env=_env(),
                                              stdout=subprocess.DEVNULL, stderr=err))
        for i, p in enumerate(procs):
            assert p.wait(timeout=300) == 0, (logs / f"{round_}.{i}.txt").read_text()[-2000:]
        now = files(out)
        winner = next((name for name, want in expected.items() if now == want), None)
        assert winner is not None, f"round {round_}: {sorted(now)} is neither input's rig"
        root = Sdf.Layer.OpenAsAnonymous(str(out / "rig.usda"))
        builds = {stamp(Sdf.Layer.OpenAsAnonymous(str(p)))[0] for p in layers_of_build(out / "rig.usda").values()}
        assert builds == {stamp(root)[0]}
    assert hidden(out) == []


def _bake_until_writing(shot: Path, out: Path) -> subprocess.Popen:
    """A 10,000-frame bake in another process, returned once its temporary output exists."""
    proc = subprocess.Popen([sys.executable, "-m", "usdrig", "bake", str(shot), "-o", str(out), "--quiet",
                             "--end", "10000"], env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 300
    while not any(p.name.startswith(f".{out.stem}.") for p in out.parent.iterdir()):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise AssertionError(f"the bake never started writing: {proc.communicate()}")
        time.sleep(0.005)
    return proc


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_during_a_long_bake_leaves_the_previous_output(default_rigs, cli, tmp_path, signum):
    for f in default_rigs["biped"].glob("rig*.usda"):
        shutil.copy(f, tmp_path / f.name)
    shot = readme_shot(tmp_path)
    run_ok(cli, "bake", shot, "-o", tmp_path / "anim.usda", "--quiet")  # the previous output: 48 frames
    before = files(tmp_path)
    proc = _bake_until_writing(shot, tmp_path / "anim.usda")
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode != 0 and b"Traceback" not in err, err
    if signum == signal.SIGTERM:
        assert proc.returncode == -signal.SIGTERM  # after cleaning up, it dies of the signal as usual
    assert files(tmp_path) == before and hidden(tmp_path) == []
