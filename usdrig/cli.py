"""The `usdrig` command line: one small Typer function per command, parsing only."""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

import typer

from . import __version__
from .errors import UsdrigError

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="USD-native procedural auto-rigger for bipeds and quadrupeds.")
widgets_app = typer.Typer(no_args_is_help=True, help="Read and edit a widget layer without a DCC.")
app.add_typer(widgets_app, name="widgets")
pose_app = typer.Typer(no_args_is_help=True, help="The pose library: save, apply (transfer), mirror.")
app.add_typer(pose_app, name="pose")


def _parts_list(text: Optional[str]) -> Optional[list[str]]:
    if text is None:
        return None
    return [p.strip() for p in text.split(",") if p.strip()]


@app.command()
def init(
    out: Path = typer.Option(..., "-o", "--output", help="The user's widget layer to write (.usda)."),
    biped: bool = typer.Option(False, "--biped", help="Biped template (A-pose, 1.8 m)."),
    quadruped: bool = typer.Option(False, "--quadruped", help="Quadruped template (dog, 0.62 m at the withers)."),
    template: Optional[str] = typer.Option(None, "--template", help="Template by name (biped, quadruped)."),
    parts: Optional[str] = typer.Option(None, "--parts", help="Comma-separated part types to create (default: all)."),
    height: Optional[float] = typer.Option(None, "--height", help="Character height in metres (quadruped: at the withers)."),
    up_axis: str = typer.Option("Y", "--up-axis", help="Y or Z."),
    meters_per_unit: float = typer.Option(1.0, "--meters-per-unit", help="Stage units: 1 = metres, 0.01 = centimetres."),
    force: bool = typer.Option(False, "--force", help="Overwrite existing files."),
):
    """Write a widget layer (and the template copy it sublayers) to fit to a character."""
    from . import widgets

    chosen = [name for name, flag in (("biped", biped), ("quadruped", quadruped)) if flag]
    if template:
        chosen.append(template)
    if len(chosen) != 1:
        raise UsdrigError("choose one template: --biped, --quadruped or --template NAME")
    files = widgets.init(out, chosen[0], _parts_list(parts), height, up_axis, meters_per_unit, force)
    typer.echo(f"wrote {', '.join(str(f) for f in files)}")


@app.command()
def build(
    widget_file: Path = typer.Argument(..., help="The widget layer."),
    out: Path = typer.Option(..., "-o", "--output", help="The rig's root layer to write."),
    keep_asymmetry: bool = typer.Option(False, "--keep-asymmetry",
                                        help="Keep right widgets that have their own authored positions."),
):
    """Build the skeleton and rig layers from a widget layer."""
    from .build import build as run_build

    result = run_build(widget_file, out, keep_asymmetry)
    typer.echo(f"wrote {', '.join(str(f) for f in result.files)} ({len(result.plan.joints)} joints, "
               f"{result.counts['controls']} controls, {result.counts['operators']} operators)")


@app.command("eval")
def eval_command(
    shot: Path = typer.Argument(..., help="A rig or a shot layer over one."),
    time: float = typer.Option(0.0, "--time", help="Time code to evaluate."),
    format: str = typer.Option("json", "--format", help="json or text."),
    matrices: bool = typer.Option(False, "--matrices", help="Joint world matrices instead of positions."),
    space: str = typer.Option("world", "--space", help="world (the stage's: the SkelRoot's placement "
                              "included) or skeleton (the Skeleton's own space)."),
    controls: bool = typer.Option(False, "--controls", help="Add every control's world matrix (in --space)."),
):
    """Evaluate the rig at a time: joint world positions (or matrices), optionally the controls'."""
    from .joint_query import query

    if format not in ("text", "json"):
        raise UsdrigError(f"--format must be text or json, not '{format}'")
    if space not in ("world", "skeleton"):
        raise UsdrigError(f"--space must be world or skeleton, not '{space}'")
    result = query(shot, time, space, matrices, controls)
    if result.note:
        typer.echo(result.note, err=True)
    if format == "json":
        typer.echo(json.dumps(result.data, indent=1))
        return
    for token, value in {**result.data["joints"], **result.data.get("controls", {})}.items():
        typer.echo(f"{token}: {value}")


@app.command()
def bake(
    shot: Path = typer.Argument(..., help="A shot layer over a rig (or the rig)."),
    out: Path = typer.Option(..., "-o", "--output", help="The animation layer to write."),
    start: Optional[float] = typer.Option(None, "--start", help="First frame (default: the stage's start)."),
    end: Optional[float] = typer.Option(None, "--end", help="Last frame (default: the stage's end)."),
    step: float = typer.Option(1.0, "--step", help="Frame step."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
    no_sublayer: bool = typer.Option(False, "--no-sublayer", help="Write only the animation (no sublayer to the shot)."),
):
    """Evaluate the rig over a frame range and write a UsdSkel SkelAnimation."""
    from .bake import bake as run_bake

    result = run_bake(shot, out, start, end, step, quiet, sublayer=not no_sublayer)
    if not quiet:
        typer.echo(f"wrote {result.file} ({result.frames} frames; evaluate {result.evaluate_seconds:.3f} s, "
                   f"write {result.write_seconds:.3f} s)")


@pose_app.command("save")
def pose_save(
    shot: Path = typer.Argument(...),
    time: float = typer.Option(0.0, "--time"),
    out: Path = typer.Option(..., "-o", "--output"),
):
    """Save the control values at a time (only those off rest) as a pose layer."""
    from . import pose

    count = pose.save(shot, time, out)
    typer.echo(f"wrote {out} ({count} channels)")


@pose_app.command("apply")
def pose_apply(
    pose_file: Path = typer.Argument(...),
    to: Path = typer.Option(..., "--to", help="The shot (or rig) to pose."),
    time: float = typer.Option(0.0, "--time"),
    out: Path = typer.Option(..., "-o", "--output"),
):
    """Write a pose onto a rig's controls at a time (another character: translations scale)."""
    from . import pose

    missing = pose.apply(pose_file, to, time, out)
    for name in missing:
        typer.echo(f"usdrig: warning: {to}: no control channel {name}; skipped", err=True)
    typer.echo(f"wrote {out}")


@pose_app.command("mirror")
def pose_mirror(
    pose_file: Path = typer.Argument(...),
    out: Optional[Path] = typer.Option(None, "-o", "--output"),
    flip: bool = typer.Option(False, "--flip", help="Mirror the pose file in place."),
):
    """Mirror a pose: L and R swap, the centre reflects; twice gives the pose back."""
    from . import pose

    if (out is None) == (not flip):
        raise UsdrigError("give -o OUTPUT, or --flip to mirror the pose file in place")
    pose.mirror(pose_file, out)
    typer.echo(f"wrote {out or pose_file}")


@app.command()
def match(
    shot: Path = typer.Argument(...),
    part: str = typer.Option(..., "--part", help="Body part instance, e.g. arm_L, leg_R, hind_leg_L."),
    to: str = typer.Option(..., "--to", help="fk or ik."),
    time: float = typer.Option(0.0, "--time"),
    out: Path = typer.Option(..., "-o", "--output"),
):
    """Match FK to IK (or IK to FK) so the limb does not move when the switch flips."""
    from .match import match as run_match

    run_match(shot, part, to, time, out)
    typer.echo(f"wrote {out}")


@app.command()
def validate(
    file: Optional[Path] = typer.Argument(None, help="A rig (or shot) to check."),
    format: str = typer.Option("text", "--format", help="text or json."),
    strict: bool = typer.Option(False, "--strict", help="Warnings fail too."),
    rules: Optional[str] = typer.Option(None, "--rules", help="Comma-separated rule ids to run (default: all)."),
    list_rules: bool = typer.Option(False, "--list-rules", help="Print the rules and exit."),
):
    """Check a rig for CI: USD compliance, schema integrity, rig criteria. Exit 1 on errors."""
    from . import validate as checks

    if format not in ("text", "json"):
        raise UsdrigError(f"--format must be text or json, not '{format}'")
    if list_rules:
        for rule, (severity, text) in checks.RULES.items():
            typer.echo(f"{rule:24} {severity:8} {text}")
        return
    if file is None:
        raise UsdrigError("give a file to validate (or --list-rules)")
    report = checks.validate(file, _parts_list(rules))
    data = report.as_dict()
    if format == "json":
        typer.echo(json.dumps(data, indent=2))
    else:
        for f in data["findings"]:
            typer.echo(f"{f['severity']:7} {f['rule']:22} {f['prim']}: {f['message']}")
        typer.echo(f"{file}: {data['counts']['error']} error(s), {data['counts']['warning']} warning(s)")
    failed = data["counts"]["error"] > 0 or (strict and data["counts"]["warning"] > 0)
    raise typer.Exit(1 if failed else 0)


@app.command()
def render(
    file: Path = typer.Argument(..., help="A widget layer, a rig or a shot."),
    out: Path = typer.Option(..., "-o", "--output", help="PNG to write."),
    view: str = typer.Option("front", "--view", help="front, side, top, three-quarter or all."),
    time: float = typer.Option(0.0, "--time", help="Time to pose a shot at."),
    size: str = typer.Option("1600x1200", "--size", help="WIDTHxHEIGHT in pixels."),
    mesh: Optional[Path] = typer.Option(None, "--mesh", help="A mesh to draw as a silhouette."),
    labels: bool = typer.Option(False, "--labels", help="Name widgets and joints."),
    frames: Optional[str] = typer.Option(None, "--frames", help="START:END:STEP, a strip of frames."),
):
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
    typer.echo(f"wrote {out}")


@app.command()
def bind(
    rig: Path = typer.Argument(..., help="The rig to bind to."),
    mesh: Path = typer.Option(..., "--mesh", help="The character mesh (never modified)."),
    out: Path = typer.Option(..., "-o", "--output", help="The character layer to write (.usda)."),
    max_influences: int = typer.Option(4, "--max-influences", help="Influences per vertex (1..8)."),
    method: str = typer.Option("heat", "--method", help="heat (bone heat diffusion) or nearest."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
):
    """Compute automatic skin weights and bind a mesh to the rig's skeleton."""
    from .bind import bind as run_bind

    result = run_bind(rig, mesh, out, max_influences, method, quiet)
    typer.echo(f"wrote {', '.join(str(f) for f in result.files)} ({result.vertices} points, "
               f"{result.influences} influences; solver {result.solver}; visibility {result.visibility}; "
               f"{result.seconds:.2f} s)")


@app.command("schema-path")
def schema_path():
    """Print the schema plugin folder (for PXR_PLUGINPATH_NAME in DCCs)."""
    from .resources import schemas_dir

    typer.echo(str(schemas_dir()))


@app.command()
def version():
    """Print the usdrig version."""
    typer.echo(__version__)


@widgets_app.command("list")
def widgets_list(
    widget_file: Path = typer.Argument(...),
    format: str = typer.Option("text", "--format", help="text or json."),
):
    """List widgets: name, parent, side, part and world position."""
    from . import widgets

    if format not in ("text", "json"):
        raise UsdrigError(f"--format must be text or json, not '{format}'")
    rows = widgets.listing(widget_file)
    if format == "json":
        typer.echo(json.dumps(rows, indent=2))
        return
    for r in rows:
        x, y, z = r["position"]
        typer.echo(f"{r['name']:<24} {r['side']} {r['part']:<14} {x:10.4f} {y:10.4f} {z:10.4f}  <- {r['parent'] or '-'}")


@widgets_app.command("set", context_settings={"ignore_unknown_options": True})
def widgets_set(
    widget_file: Path = typer.Argument(...),
    name: Optional[str] = typer.Argument(None),
    x: Optional[float] = typer.Argument(None),
    y: Optional[float] = typer.Argument(None),
    z: Optional[float] = typer.Argument(None),
    from_json: Optional[Path] = typer.Option(None, "--from-json", help="JSON object: widget name -> [x, y, z]."),
):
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
    typer.echo(f"moved {len(positions)} widget(s) in {widget_file}")


@widgets_app.command("mirror")
def widgets_mirror(widget_file: Path = typer.Argument(...)):
    """Write the mirrored left positions onto the right widgets (for viewing)."""
    from . import widgets

    count = widgets.mirror(widget_file)
    typer.echo(f"mirrored {count} widget(s) in {widget_file}")


@widgets_app.command("add")
def widgets_add(
    widget_file: Path = typer.Argument(...),
    part: str = typer.Argument(..., help="Part type, e.g. tail, arm, ear."),
    side: str = typer.Option("C", "--side", help="L, R or C."),
    parent: str = typer.Option(..., "--parent", help="Widget to attach the part to."),
    single: bool = typer.Option(False, "--single", help="Sided parts: add only this side, no mirror twin."),
):
    """Add one body part's widgets (a tail on a biped, a second pair of arms)."""
    from . import widgets

    added = widgets.add_part(widget_file, part, side, parent, both_sides=not single)
    typer.echo(f"added {len(added)} widget(s): {', '.join(added)}")


def main(argv: Optional[list[str]] = None) -> None:
    """Entry point: one-line errors and exit code 2 for unusable input (usage errors too)."""
    try:
        app(args=argv, prog_name="usdrig")
    except UsdrigError as exc:
        typer.echo(f"usdrig: error: {exc}", err=True)
        sys.exit(exc.exit_code)
