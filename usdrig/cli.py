"""The `usdrig` command line: one small function per command, parsing only.

The front is the standard library's argparse, not a CLI framework: a pipeline runs each
command as a whole process, and Typer's import (pydantic for its argument coercion, rich
for its help panels) cost about as much as the build itself. Each command imports the
library modules it needs inside its function, so `usdrig build` never loads the
evaluator (numba), matplotlib, scipy or trimesh. Usage errors are argparse's own: a
usage line and one error line, exit 2; errors of the input are one line
`usdrig: error: ...` with the UsdrigError's exit code. Help text is printed as written.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import signal
import sys
from pathlib import Path
from typing import Optional

from . import __version__
from .errors import UsdrigError


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Help as written, with 'Usage:' and the default of every option that has one."""

    def add_usage(self, usage, actions, groups, prefix=None):
        super().add_usage(usage, actions, groups, "Usage: " if prefix is None else prefix)

    def _get_help_string(self, action):
        text = action.help or ""
        if action.option_strings and not any(action.default is v for v in (None, False, argparse.SUPPRESS)):
            text += " [default: %(default)s]"
        return text


DOC = "USD-native procedural auto-rigger for bipeds and quadrupeds."
GROUPS = {"pose": "The pose library: save, apply (transfer), mirror.",
          "widgets": "Read and edit a widget layer without a DCC."}
# ("build",) or ("widgets", "set") -> (function, arguments), in the order of the help listing
COMMANDS: dict[tuple[str, ...], tuple] = {}


def arg(*names: str, **options):
    """One argparse argument of a command: positional by name, or options ('-o', '--output')."""
    return names, options


def command(name: str, *arguments, group: str | None = None):
    """Register a function as a command: its docstring is the help, its keyword
    parameters are the arguments' destinations."""

    def register(fn):
        COMMANDS[(group, name) if group else (name,)] = (fn, arguments)
        return fn

    return register


class _Parser(argparse.ArgumentParser):
    """argparse's parser, reading '-1e308', '-inf' and '-nan' as the negative numbers they are
    (argparse knows only '-2' and '-0.5'; no usdrig option looks like a number), and with
    usdrig's one-line errors (argparse's own print the usage first)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$",
                                                   re.IGNORECASE)

    def error(self, message: str):
        """`usdrig: error: eval: argument --time: ... (see 'usdrig eval --help')`, exit 2."""
        command = self.prog.removeprefix("usdrig").strip()
        echo(f"usdrig: error: {command + ': ' if command else ''}{' '.join(message.split())} "
             f"(see '{self.prog} --help')", err=True)
        sys.exit(2)


def _doc(fn) -> str:
    return (fn.__doc__ or "").strip()


def _fill(parser: argparse.ArgumentParser, fn, arguments) -> argparse.ArgumentParser:
    for names, options in arguments:
        parser.add_argument(*names, **options)
    parser.set_defaults(_run=fn, _parser=parser)
    return parser


def parser() -> argparse.ArgumentParser:
    """The whole command tree: for --help, --version and a mistyped command."""
    app = _Parser(prog="usdrig", description=DOC, formatter_class=_Formatter)
    app.add_argument("--version", action="version", version=__version__, help="Print the usdrig version and exit.")
    top = app.add_subparsers(title="commands", metavar="COMMAND")  # subparsers are _Parser too
    groups = {}
    for path, (fn, arguments) in COMMANDS.items():
        level = top
        if len(path) == 2:
            if path[0] not in groups:  # a group alone prints its help
                group = top.add_parser(path[0], help=GROUPS[path[0]], description=GROUPS[path[0]],
                                       formatter_class=_Formatter)
                group.set_defaults(_parser=group)
                groups[path[0]] = group.add_subparsers(title="commands", metavar="COMMAND")
            level = groups[path[0]]
        _fill(level.add_parser(path[-1], help=_doc(fn).splitlines()[0], description=_doc(fn),
                               formatter_class=_Formatter), fn, arguments)
    return app


def _command_parser(path: tuple[str, ...]) -> argparse.ArgumentParser:
    """The parser of one command alone, the same as its place in the tree (same prog,
    usage and errors): building all of them costs more than a joint plan."""
    fn, arguments = COMMANDS[path]
    return _fill(_Parser(prog=" ".join(("usdrig",) + path), description=_doc(fn), formatter_class=_Formatter),
                 fn, arguments)


def _blas_threads() -> None:
    """One OpenBLAS thread unless the user says otherwise: numpy starts OpenBLAS's thread
    pool when it loads, and that start was 40 % of numpy's import on 2 cores (more on many),
    for threads no command uses: their numpy work is 4x4 matrices, which OpenBLAS never
    spreads, and bind's factorisations run side by side in its own threads (with OpenBLAS's
    threads as well, bind of 150k points took 5.0 s instead of 4.6). Only before numpy
    loads (a pipeline calling main() in its own process is left alone)."""
    if "numpy" not in sys.modules:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


# Commands whose process ends as soon as their work is written and printed: tearing down
# bind's modules (pxr, scipy, numpy, embree) took about 50 ms (up to 100 under load), a
# tenth of a small mesh's whole command, and none of it is bind's (its files are committed
# and synced by then, its threads joined).
QUICK_EXIT = {("bind",)}


def _quick_exit() -> None:
    """Exit 0 at once, without the interpreter's teardown (modules, atexit handlers):
    only for a QUICK_EXIT command that succeeded, run as a whole process with no tracer or
    profiler (coverage, cProfile) waiting to write its results at exit."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


def echo(message: str = "", err: bool = False) -> None:
    print(message, file=sys.stderr if err else sys.stdout)


def _output(help_text: str, required: bool = True):
    return arg("-o", "--output", dest="out", type=Path, required=required, metavar="FILE", help=help_text)


def _parts_list(text: Optional[str]) -> Optional[list[str]]:
    if text is None:
        return None
    return [p.strip() for p in text.split(",") if p.strip()]


@command("init",
         _output("The user's widget layer to write (.usda)."),
         arg("--biped", action="store_true", help="Biped template (A-pose, 1.8 m)."),
         arg("--quadruped", action="store_true", help="Quadruped template (dog, 0.62 m at the withers)."),
         arg("--template", metavar="NAME", help="Template by name (biped, quadruped)."),
         arg("--parts", metavar="LIST", help="Comma-separated part types to create (default: all)."),
         arg("--height", type=float, metavar="M", help="Character height in metres (quadruped: at the withers)."),
         arg("--up-axis", default="Y", metavar="AXIS", help="Y or Z."),
         arg("--meters-per-unit", type=float, default=1.0, metavar="M",
             help="Stage units: 1 = metres, 0.01 = centimetres."),
         arg("--force", action="store_true", help="Overwrite existing files."))
def init(out, biped, quadruped, template, parts, height, up_axis, meters_per_unit, force):
    """Write a widget layer (and the template copy it sublayers) to fit to a character."""
    from . import widgets

    chosen = [name for name, flag in (("biped", biped), ("quadruped", quadruped)) if flag]
    if template:
        chosen.append(template)
    if len(chosen) != 1:
        raise UsdrigError("choose one template: --biped, --quadruped or --template NAME")
    files = widgets.init(out, chosen[0], _parts_list(parts), height, up_axis, meters_per_unit, force)
    echo(f"wrote {', '.join(str(f) for f in files)}")


def _into_folder(help_text: str):
    """-o as typed: a trailing '/' asks for one output per input in that folder."""
    return arg("-o", "--output", dest="out", required=True, metavar="FILE|FOLDER/", help=help_text)


def _folder(out: str) -> bool:
    """-o FOLDER/ (one input into a folder). An existing folder named without the '/' is
    still refused as the output file it would have to be."""
    return out.endswith(("/", os.sep))


def _printed(result, quiet: bool = False) -> int:
    """A batch's failures on stderr, its summary on stdout; its exit code."""
    for line in result.err:
        echo(line, err=True)
    for line in [] if quiet else result.out:
        echo(line)
    return result.code


def _many(kind: str, inputs: list[Path], out: str, quiet: bool, **options) -> int:
    """Several inputs (or a folder output): one job each on the batch's local pool."""
    from .batch.command import many

    if not (_folder(out) or Path(out).is_dir()):
        raise UsdrigError(f"{kind}: several inputs are written into a folder: give -o FOLDER/, not '{out}'")
    return _printed(many(kind, inputs, Path(out), {k: v for k, v in options.items() if v is not None}, quiet), quiet)


@command("build",
         arg("widget_file", type=Path, nargs="+", help="The widget layer (several: -o FOLDER/, one rig each)."),
         _into_folder("The rig's root layer to write, or a folder for several (hero.widgets.usda -> "
                      "FOLDER/hero.usda)."),
         arg("--keep-asymmetry", action="store_true",
             help="Keep right widgets that have their own authored positions."))
def build(widget_file, out, keep_asymmetry):
    """Build the skeleton and rig layers from a widget layer."""
    if len(widget_file) > 1 or _folder(out):
        return _many("build", widget_file, out, False, keep_asymmetry=keep_asymmetry)
    from .build import build as run_build

    result = run_build(widget_file[0], out, keep_asymmetry)
    echo(f"wrote {', '.join(str(f) for f in result.files)} ({len(result.plan.joints)} joints, "
         f"{result.counts['controls']} controls, {result.counts['operators']} operators)")


@command("eval",
         arg("shot", type=Path, help="A rig or a shot layer over one."),
         arg("--time", type=float, default=0.0, help="Time code to evaluate."),
         arg("--format", default="json", help="json or text."),
         arg("--matrices", action="store_true", help="Joint world matrices instead of positions."),
         arg("--space", default="world", help="world (the stage's: the SkelRoot's placement included) or "
             "skeleton (the Skeleton's own space)."),
         arg("--controls", action="store_true", help="Add every control's world matrix (in --space)."))
def eval_command(shot, time, format, matrices, space, controls):
    """Evaluate the rig at a time: joint world positions (or matrices), optionally the controls'."""
    from .joint_query import query

    if format not in ("text", "json"):
        raise UsdrigError(f"--format must be text or json, not '{format}'")
    if space not in ("world", "skeleton"):
        raise UsdrigError(f"--space must be world or skeleton, not '{space}'")
    result = query(shot, time, space, matrices, controls)
    if result.note:
        echo(result.note, err=True)
    if format == "json":
        echo(json.dumps(result.data, indent=1))
        return
    for token, value in {**result.data["joints"], **result.data.get("controls", {})}.items():
        echo(f"{token}: {value}")


@command("blender",
         arg("rig", type=Path, nargs="?", help="The USD rig (or a shot over one) to build in Blender."),
         _output("The .blend (a rig), .zip (--addon) or .usda shot (--import-keys, --export-shot) to write."),
         arg("--blender", type=Path, metavar="PATH", help="A Blender executable (run with -b --python); "
             "default: the bpy module in usdrig's own environment."),
         arg("--shot", type=Path, help="Key the Blender rig with this USD shot's animation."),
         arg("--addon", action="store_true", help="Write the Blender add-on (File > Import/Export, the picker)."),
         arg("--import-keys", type=Path, metavar="KEYS", help="Keys JSON exported from Blender: write a USD shot."),
         arg("--export-shot", type=Path, metavar="BLEND", help="A .blend whose animation to write as a USD shot."),
         arg("--per-key", action="store_true", help="With --export-shot: only the keyed frames."))
def blender(rig, out, blender, shot, addon, import_keys, export_shot, per_key):
    """A live Blender rig from a USD rig, the add-on, or Blender's animation back to USD."""
    from .blender import run

    if addon:
        from .blender.addon import write_addon

        echo(f"wrote {write_addon(out)}")
        return
    if rig is None:
        raise UsdrigError("give the USD rig (RIG), or --addon")
    if import_keys is not None:
        echo(f"wrote {out} ({run.import_keys(import_keys, rig, out)} channels)")
    elif export_shot is not None:
        echo(f"wrote {out} ({run.export_shot(export_shot, rig, out, blender, per_key)} channels)")
    else:
        desc = run.build_blend(rig, out, blender, shot)
        echo(f"wrote {out} ({len(desc['joints'])} deform bones, "
             f"{sum(1 for x in desc['xforms'] if x.get('control'))} controls, {len(desc['operators'])} operators)")


@command("bake",
         arg("shot", type=Path, nargs="+", help="A shot layer over a rig (several: -o FOLDER/, one layer each)."),
         _into_folder("The animation layer to write, or a folder for several (s01.usda -> FOLDER/s01.anim.usda)."),
         arg("--start", type=float, help="First frame (default: the stage's start)."),
         arg("--end", type=float, help="Last frame (default: the stage's end)."),
         arg("--step", type=float, default=1.0, help="Frame step."),
         arg("--quiet", action="store_true", help="No progress bar."),
         arg("--no-sublayer", action="store_true", help="Write only the animation (no sublayer to the shot)."))
def bake(shot, out, start, end, step, quiet, no_sublayer):
    """Evaluate the rig over a frame range and write a UsdSkel SkelAnimation."""
    if len(shot) > 1 or _folder(out):
        return _many("bake", shot, out, quiet, start=start, end=end, step=step, sublayer=not no_sublayer)
    from .bake import bake as run_bake

    result = run_bake(shot[0], out, start, end, step, quiet, sublayer=not no_sublayer)
    if not quiet:
        echo(f"wrote {result.file} ({result.frames} frames; evaluate {result.evaluate_seconds:.3f} s, "
             f"write {result.write_seconds:.3f} s)")


def _selection(only_changed: str):
    """The options that choose which controls a pose holds (save) or writes (apply)."""
    return (arg("--parts", metavar="LIST", help="Only the controls of these part instances (arm_L,hand_L)."),
            arg("--controls", metavar="LIST", help="Only these controls (ik_hand_L,ctl_head_C); with --parts: both."),
            arg("--only-changed", action="store_true", help=only_changed))


@command("save",
         arg("shot", type=Path, help="A shot (or rig)."),
         arg("--time", type=float, default=0.0, help="Time to read the controls at."),
         _output("The pose layer to write."),
         *_selection("Only the channels off rest: a sparse pose, which leaves the rest to the target."), group="pose")
def pose_save(shot, time, out, parts, controls, only_changed):
    """Save the controls' values at a time (every channel, rest ones too) as a pose layer."""
    from . import pose

    count = pose.save(shot, time, out, _parts_list(parts), _parts_list(controls), only_changed)
    echo(f"wrote {out} ({count} channels)")


@command("apply",
         arg("pose_file", type=Path, help="The pose layer."),
         arg("--to", type=Path, required=True, metavar="FILE", help="The shot (or rig) to pose."),
         arg("--time", type=float, default=0.0, help="Time to write the pose at."),
         _output("The posed shot to write."),
         *_selection("Skip the pose's channels at rest: the target keeps its own values there."), group="pose")
def pose_apply(pose_file, to, time, out, parts, controls, only_changed):
    """Write a pose onto a rig's controls at a time (another character: translations scale)."""
    from . import pose

    missing = pose.apply(pose_file, to, time, out, _parts_list(parts), _parts_list(controls), only_changed)
    for name in missing:
        echo(f"usdrig: warning: {to}: no control channel {name}; skipped", err=True)
    echo(f"wrote {out}")


@command("mirror",
         arg("pose_file", type=Path, help="The pose layer."),
         _output("The mirrored pose to write.", required=False),
         arg("--flip", action="store_true", help="Mirror the pose file in place."), group="pose")
def pose_mirror(pose_file, out, flip):
    """Mirror a pose: L and R swap, the centre reflects; twice gives the pose back."""
    from . import pose

    if (out is None) == (not flip):
        raise UsdrigError("give -o OUTPUT, or --flip to mirror the pose file in place")
    pose.mirror(pose_file, out)
    echo(f"wrote {out or pose_file}")


@command("match",
         arg("shot", type=Path, help="A shot (or rig)."),
         arg("--part", required=True, help="Body part instance, e.g. arm_L, leg_R, hind_leg_L, spine_C, tail_C."),
         arg("--to", required=True, help="fk or ik."),
         arg("--time", type=float, help="Time to match at (default 0; the frame before keeps the old values)."),
         arg("--frames", metavar="S:E", help="Match at every frame from S to E."),
         arg("--keys", action="store_true", help="Match at every key of the part's controls and switch "
             "(exact at those times only; --frames for every frame)."),
         _output("The matched shot to write."))
def match(shot, part, to, time, frames, keys, out):
    """Match FK to IK (or IK to FK) so the part does not move when its switch flips."""
    from .match import match as run_match
    from .rekey import parse_frames, residual_warning

    result = run_match(shot, part, to, out, time, parse_frames(frames) if frames else None, keys)
    warning = residual_warning(f"{shot}:{part}", f"match to {to}", result.residuals)
    if warning:
        echo(f"usdrig: warning: {warning}", err=True)
    echo(f"wrote {out}")


@command("controls",
         arg("rig", type=Path, help="A rig (or a shot over one)."),
         arg("--format", default="text", help="text or json."),
         arg("--part", metavar="PART", help="Only this part instance (arm_L, hand_R, spine_C)."))
def controls_command(rig, format, part):
    """List every control: part, side, purpose, channels, rotation order, attributes with docs."""
    from .control_list import listing, text_lines

    if format not in ("text", "json"):
        raise UsdrigError(f"--format must be text or json, not '{format}'")
    rows = listing(rig, part)
    echo(json.dumps({"controls": rows}, indent=1) if format == "json" else "\n".join(text_lines(rows)))


@command("switch",
         arg("shot", type=Path, help="A shot (or rig)."),
         arg("--control", required=True, help="The control holding the attribute, e.g. ctl_head_C."),
         arg("--attr", required=True, help="A space or follow attribute, e.g. followNeck."),
         arg("--to", type=float, required=True, metavar="VALUE", help="The new value (0..1)."),
         arg("--time", type=float, help="Switch at this time (the frame before keeps the old values)."),
         arg("--frames", metavar="S:E", help="Switch at every frame from S to E."),
         arg("--keys", action="store_true", help="Switch at every key of the attribute and of the controls it moves "
             "(exact at those times only; --frames for every frame)."),
         _output("The switched shot to write."))
def switch(shot, control, attr, to, time, frames, keys, out):
    """Set a space or follow attribute and re-key the controls it moves, so no joint pops."""
    from .rekey import parse_frames, residual_warning
    from .switch import switch as run_switch

    if time is None and frames is None and not keys:
        raise UsdrigError("give --time T, --frames S:E or --keys")
    result = run_switch(shot, control, attr, to, out, time, parse_frames(frames) if frames else None, keys)
    warning = residual_warning(f"{shot}:{control}", f"switching {attr}", result.residuals)
    if warning:
        echo(f"usdrig: warning: {warning}", err=True)
    worst = max(r for _, r in result.residuals)
    between = " (only the keys: between them the new keys interpolate; --frames keys every frame)" if keys else ""
    echo(f"wrote {out} ({', '.join(result.controls)} re-keyed at {len(result.residuals)} time(s); "
         f"joints within {worst:.1e} m at those times{between})")


@command("validate",
         arg("file", type=Path, nargs="?", help="A rig (or shot) to check."),
         arg("--format", default="text", help="text or json."),
         arg("--strict", action="store_true", help="Warnings fail too."),
         arg("--rules", metavar="LIST", help="Comma-separated rule ids to run (default: all)."),
         arg("--list-rules", action="store_true", help="Print the rules and exit."))
def validate(file, format, strict, rules, list_rules):
    """Check a rig for CI: USD compliance, schema integrity, rig criteria. Exit 1 on errors."""
    from . import validate as checks

    if format not in ("text", "json"):
        raise UsdrigError(f"--format must be text or json, not '{format}'")
    if list_rules:
        for rule, (severity, text) in checks.RULES.items():
            echo(f"{rule:24} {severity:8} {text}")
        return 0
    if file is None:
        raise UsdrigError("give a file to validate (or --list-rules)")
    report = checks.validate(file, _parts_list(rules))
    data = report.as_dict()
    if format == "json":
        echo(json.dumps(data, indent=2))
    else:
        for f in data["findings"]:
            echo(f"{f['severity']:7} {f['rule']:22} {f['prim']}: {f['message']}")
        echo(f"{file}: {data['counts']['error']} error(s), {data['counts']['warning']} warning(s)")
    failed = data["counts"]["error"] > 0 or (strict and data["counts"]["warning"] > 0)
    return 1 if failed else 0


@command("render",
         arg("file", type=Path, help="A widget layer, a rig or a shot."),
         _output("PNG to write."),
         arg("--view", default="front", help="front, side, top, three-quarter or all."),
         arg("--time", type=float, default=0.0, help="Time to pose a shot at."),
         arg("--size", default="1600x1200", help="WIDTHxHEIGHT in pixels."),
         arg("--mesh", type=Path, metavar="FILE", help="A mesh to draw as a silhouette."),
         arg("--labels", action="store_true", help="Name widgets and joints."),
         arg("--frames", metavar="START:END:STEP", help="START:END:STEP, a strip of frames."))
def render(file, out, view, time, size, mesh, labels, frames):
    """Draw widgets, a rig (bones and control shapes) or a posed frame to a PNG."""
    from .render import render as run_render

    strip = None
    if frames is not None:
        try:
            strip = tuple(float(v) for v in frames.split(":"))
            assert len(strip) == 3 and strip[2] > 0
        except (ValueError, AssertionError):
            raise UsdrigError(f"--frames must be START:END:STEP with STEP > 0, not '{frames}'") from None
    run_render(file, out, view=view, time=time, size=size, mesh=mesh, labels=labels, frames=strip)
    echo(f"wrote {out}")


@command("bind",
         arg("rig", type=Path, help="The rig to bind to."),
         arg("--mesh", type=Path, required=True, nargs="+", metavar="FILE",
             help="The character's mesh files: every Mesh prim in them is bound (never modified)."),
         _output("The character layer to write (.usda)."),
         arg("--max-influences", type=int, default=4, metavar="N", help="Influences per vertex (1..8)."),
         arg("--method", default="heat", help="heat (bone heat diffusion) or nearest."),
         arg("--rigid", default="auto", metavar="auto|none|PATTERN",
             help="Pieces bound to one joint: auto (small closed pieces on one joint: eyes, teeth, plates), "
                  "none, or mesh name patterns (comma-separated, with 'auto' to add the rule)."),
         arg("--strict", action="store_true", help="Warnings are failures: exit 1, nothing written."),
         arg("--quiet", action="store_true", help="No progress bar."))
def bind(rig, mesh, out, max_influences, method, rigid, strict, quiet):
    """Compute automatic skin weights and bind a character's meshes to the rig's skeleton."""
    from .bind import bind as run_bind

    result = run_bind(rig, mesh, out, max_influences, method, quiet, rigid=rigid, strict=strict,
                      warn=lambda line: echo(f"usdrig: warning: {line}", err=True))
    for bound, island, joint, why in result.rigid:
        echo(f"rigid: {bound} island {island} -> {joint} ({why})")
    echo(f"wrote {', '.join(str(f) for f in result.files)} ({len(result.meshes)} mesh(es), {result.vertices} "
         f"points, {result.influences} influences; solver {result.solver}; visibility {result.visibility}; "
         f"{result.seconds:.2f} s)")


@command("fit",
         arg("widget_file", type=Path, help="The widget layer to place (edited in place, as widgets set does)."),
         arg("--mesh", type=Path, required=True, metavar="FILE", help="The character's meshes (never modified)."),
         arg("--landmarks", type=Path, metavar="FILE", help="JSON object: widget or landmark name -> [x, y, z]."),
         arg("--report", type=Path, metavar="FILE", help="Write how each widget was found, as JSON."),
         arg("--keep-asymmetry", action="store_true", help="Fit an asymmetric mesh's right side on its own."))
def fit(widget_file, mesh, landmarks, report, keep_asymmetry):
    """Place every widget of the layer from the character's mesh."""
    from .fit import fit as run_fit
    from .fit.command import summary

    result = run_fit(widget_file, mesh, landmarks, report, keep_asymmetry)
    echo(summary(result, widget_file))


@command("batch",
         arg("manifest", type=Path, help="The jobs: a JSON or TOML manifest (docs/batch.md)."),
         arg("--workers", type=int, metavar="N", help="Local worker processes (default: every core)."),
         arg("--scheduler", metavar="ADDRESS", help="Run on a Dask distributed cluster (tcp://host:port)."),
         arg("--dry-run", action="store_true", help="Print the jobs in run order (up to date or not); run nothing."),
         arg("--report", type=Path, metavar="FILE", help="Write every job's status, time and outputs as JSON."),
         arg("--force", action="store_true", help="Run jobs whose outputs are newer than their inputs too."),
         arg("--emit-openjd", type=Path, metavar="FILE", help="Write an Open Job Description template; run nothing."),
         arg("--job", metavar="N|NAME", help="Run one job alone, here (a farm task): its position or name."),
         arg("--quiet", action="store_true", help="No progress bar."))
def batch(manifest, workers, scheduler, dry_run, report, force, emit_openjd, job, quiet):
    """Run a manifest of build, validate, bake, bind, export and render jobs: local pool, Dask or a farm."""
    from .batch.command import batch as run_batch

    return _printed(run_batch(manifest, workers, scheduler, dry_run, report, force, emit_openjd, job, quiet))


@command("export",
         arg("character", type=Path, nargs="?", help="The bound character (usdrig bind's output)."),
         arg("--anim", type=Path, action="append", metavar="FILE",
             help="A baked shot (usdrig bake's output), one clip; repeat for more."),
         _output("The .glb (or .gltf, its .bin beside it) to write.", required=False),
         arg("--naming", metavar="PROFILE", help="Engine joint names: unreal, unity or mixamo."),
         arg("--merge-twist", action="store_true", help="Fold twist joints' weights into their parents; drop them."),
         arg("--root-motion", action="store_true", help="Add a root joint carrying the hips' ground-plane motion."),
         arg("--no-scale", nargs="?", const="refuse", metavar="refuse|strip",
             help="No scale channels: refuse a scaled joint (the default) or strip scales, keeping positions."),
         arg("--max-influences", type=int, default=4, metavar="N", help="Influences per vertex: 4, or 8 (JOINTS_1)."),
         arg("--check", type=Path, metavar="FILE", help="Run the Khronos glTF Validator on FILE and print its "
             "summary instead (exit 1 on errors)."))
def export_command(character, anim, out, naming, merge_twist, root_motion, no_scale, max_influences, check):
    """Write a glTF for game engines (deform skeleton, skins, baked shots), or --check one."""
    if check is not None:
        if character is not None or out is not None or anim:
            raise UsdrigError("--check FILE takes no character, --anim or -o")
        from .export.validator import check as run_check

        report = run_check(check)
        for line in report.lines():
            echo(line)
        return 1 if report.counts["error"] else 0
    if character is None or out is None:
        raise UsdrigError("give the character and -o OUTPUT (or --check FILE)")
    from .export import export

    result = export(character, out, anim or [], naming, merge_twist, root_motion, no_scale, max_influences)
    clips = "".join(f", {name} ({frames} frames)" for name, frames in result.clips)
    meshes = f"{result.meshes} mesh{'' if result.meshes == 1 else 'es'}"
    echo(f"wrote {', '.join(str(f) for f in result.files)} ({result.joints} joints, {meshes} of {result.vertices} "
         f"vertices{clips}; {result.size} bytes)")


@command("schema-path")
def schema_path():
    """Print the schema plugin folder (for PXR_PLUGINPATH_NAME in DCCs)."""
    from .resources import schemas_dir

    echo(str(schemas_dir()))


@command("version")
def version():
    """Print the usdrig version (as `usdrig --version` does)."""
    echo(__version__)


@command("list",
         arg("widget_file", type=Path, help="The widget layer."),
         arg("--format", default="text", help="text or json."), group="widgets")
def widgets_list(widget_file, format):
    """List widgets: name, parent, side, part and world position."""
    from . import widgets

    if format not in ("text", "json"):
        raise UsdrigError(f"--format must be text or json, not '{format}'")
    rows = widgets.listing(widget_file)
    if format == "json":
        echo(json.dumps(rows, indent=2))
        return
    for r in rows:
        x, y, z = r["position"]
        echo(f"{r['name']:<24} {r['side']} {r['part']:<14} {x:10.4f} {y:10.4f} {z:10.4f}  <- {r['parent'] or '-'}")


@command("set",
         arg("widget_file", type=Path, help="The widget layer."),
         arg("name", nargs="?", help="The widget to move."),
         arg("x", type=float, nargs="?", help="World position (stage units)."),
         arg("y", type=float, nargs="?"),
         arg("z", type=float, nargs="?"),
         arg("--from-json", type=Path, metavar="FILE", help="JSON object: widget name -> [x, y, z]."), group="widgets")
def widgets_set(widget_file, name, x, y, z, from_json):
    """Move widgets to world positions (sparse opinions in the user's layer)."""
    from . import widgets

    if from_json is not None:
        if name is not None:
            raise UsdrigError("give either NAME X Y Z or --from-json, not both")
        positions = widgets.read_positions(from_json)
    else:
        if name is None or None in (x, y, z):
            raise UsdrigError("usage: usdrig widgets set FILE NAME X Y Z (or --from-json FILE)")
        positions = {name: (x, y, z)}
    widgets.set_positions(widget_file, positions)
    echo(f"moved {len(positions)} widget(s) in {widget_file}")


@command("mirror", arg("widget_file", type=Path, help="The widget layer."), group="widgets")
def widgets_mirror(widget_file):
    """Write the mirrored left positions onto the right widgets (for viewing)."""
    from . import widgets

    count = widgets.mirror(widget_file)
    echo(f"mirrored {count} widget(s) in {widget_file}")


@command("add",
         arg("widget_file", type=Path, help="The widget layer."),
         arg("part", help="Part type, e.g. tail, arm, ear."),
         arg("--side", default="C", help="L, R or C."),
         arg("--parent", required=True, metavar="WIDGET", help="Widget to attach the part to."),
         arg("--single", action="store_true", help="Sided parts: add only this side, no mirror twin."), group="widgets")
def widgets_add(widget_file, part, side, parent, single):
    """Add one body part's widgets (a tail on a biped, a second pair of arms)."""
    from . import widgets

    added = widgets.add_part(widget_file, part, side, parent, both_sides=not single)
    echo(f"added {len(added)} widget(s): {', '.join(added)}")


def main(argv: Optional[list[str]] = None) -> None:
    """Entry point: one-line errors and exit code 2 for unusable input (usage errors too);
    a command or group named without its arguments prints its help and exits 2; Ctrl-C
    exits 130 with one line."""
    whole_process = argv is None  # the console script or `python -m usdrig`, not a caller's main([...])
    argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
    path = tuple(argv[:2]) if argv[:1] and argv[0] in GROUPS else tuple(argv[:1])
    _blas_threads()
    app, rest = (_command_parser(path), argv[len(path):]) if path in COMMANDS else (parser(), argv)
    namespace, unknown = app.parse_known_args(rest)
    options = vars(namespace)
    run, chosen = options.pop("_run", None), options.pop("_parser", app)
    if unknown:  # reported by the command they were given to, with its usage
        chosen.error(f"unrecognized arguments: {' '.join(unknown)}")
    if run is None:
        chosen.print_help()
        sys.exit(2)
    try:
        code = run(**options)
        sys.stdout.flush()  # a reader that left shows here, inside the handler, not at exit
    except UsdrigError as exc:
        echo(f"usdrig: error: {exc}", err=True)
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:  # Ctrl-C (outputs already cleaned up): one line, the shell's code
        echo("usdrig: interrupted", err=True)
        sys.exit(128 + signal.SIGINT)
    except BrokenPipeError:  # `usdrig controls rig.usda | head`: the reader left, so do we, quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # no second error when Python flushes stdout at exit
        sys.exit(128 + signal.SIGPIPE)
    if code:
        sys.exit(code)
    if whole_process and path in QUICK_EXIT and sys.gettrace() is None and sys.getprofile() is None:
        _quick_exit()
