"""The command line itself: --version, plain help text, usage errors, one parser per command."""
from __future__ import annotations

import argparse
import json
import os

import pytest

import usdrig
from usdrig import cli as usdrig_cli


def _children(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    return {name: sub for action in parser._actions if isinstance(action, argparse._SubParsersAction)
            for name, sub in action.choices.items()}


def command_paths(parser: argparse.ArgumentParser | None = None, prefix=()) -> list[tuple[str, ...]]:
    """Every command and group, read from the parser (a new command is covered unasked)."""
    out = [prefix]
    for name, sub in _children(parser or usdrig_cli.parser()).items():
        out += command_paths(sub, prefix + (name,))
    return out


def test_every_command_is_found():
    paths = command_paths()
    assert ("build",) in paths and ("widgets", "set") in paths and ("pose", "mirror") in paths
    assert len(paths) >= 20


def test_one_command_parser_is_its_place_in_the_tree():
    """main() builds only the parser of the command given: it must be the tree's, to the letter."""
    tree = usdrig_cli.parser()
    for path in usdrig_cli.COMMANDS:
        node = tree
        for name in path:
            node = _children(node)[name]
        assert usdrig_cli._command_parser(path).format_help() == node.format_help(), path


def test_version_flag_and_command(cli):
    flag, command = cli("--version"), cli("version")
    assert flag.code == 0 and command.code == 0
    assert flag.out.strip() == command.out.strip() == usdrig.__version__


def _emoji(text: str) -> list[str]:
    """Characters in the emoji and pictograph blocks (what rich's :name: codes turn into)."""
    return [c for c in text if 0x2190 <= ord(c) <= 0x2BFF or 0x1F000 <= ord(c) <= 0x1FAFF or ord(c) == 0xFE0F]


@pytest.mark.parametrize("path", command_paths(), ids=lambda p: " ".join(p) or "usdrig")
def test_help_is_plain_text(cli, path):
    result = cli(*path, "--help")
    assert result.code == 0, result.err
    assert result.out.startswith("Usage: usdrig"), result.out[:80]
    assert not _emoji(result.out), _emoji(result.out)
    assert result.out.isascii(), [c for c in result.out if not c.isascii()]


def test_render_help_shows_the_frame_syntax_literally(cli):
    out = cli("render", "--help").out
    assert "START:END:STEP" in out
    assert "--frames START:END:STEP" in " ".join(out.split())


def test_usage_error_is_one_line(cli, tmp_path):
    result = cli("build", tmp_path / "w.usda", "--nope", "-o", tmp_path / "rig.usda")
    assert result.code == 2
    assert result.err == "usdrig: error: build: unrecognized arguments: --nope (see 'usdrig build --help')\n"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args, expect", [
    (("eval", "anim.usda", "--time", "abc"), "usdrig: error: eval: argument --time: invalid float value: 'abc'"),
    (("bake", "anim.usda"), "usdrig: error: bake: the following arguments are required: -o/--output"),
    (("pose", "apply", "p.usda", "--nope"), "usdrig: error: pose apply: "),
    (("nope",), "usdrig: error: argument COMMAND: invalid choice: 'nope'"),
])
def test_every_argument_error_is_one_line(cli, tmp_path, args, expect):
    """argparse's errors (a bad value, a missing option, an unknown command) in usdrig's
    one-line form, exit 2: no usage block before them."""
    result = cli(*args)
    assert result.code == 2 and result.out == ""
    assert len(result.err.splitlines()) == 1 and result.err.startswith(expect), result.err


def test_command_or_group_alone_prints_its_help(cli):
    for path in ((), ("widgets",), ("pose",)):
        result = cli(*path)
        assert result.code == 2
        assert result.out.startswith("Usage: usdrig" + "".join(f" {p}" for p in path))


def test_negative_numbers_are_values(cli, fresh):
    """'-1.1', '-5e-2' and '-inf' are numbers, as arguments and as option values."""
    folder = fresh("biped")
    assert cli("widgets", "set", folder / "w.usda", "hand_L", "0.6", "-1.1", "-5e-2").code == 0
    rows = {r["name"]: r for r in json.loads(cli("widgets", "list", folder / "w.usda", "--format", "json").out)}
    assert rows["hand_L"]["position"] == pytest.approx([0.6, -1.1, -0.05], abs=1e-9)
    result = cli("widgets", "set", folder / "w.usda", "hand_L", "0.6", "-inf", "0")
    assert result.code == 2 and "hand_L" in result.err and "Usage" not in result.err
    result = cli("init", "--biped", "--height", "-1E3", "-o", folder / "x.usda")
    assert result.code == 2 and result.err.startswith("usdrig: error:") and "height" in result.err


def test_a_reader_that_leaves_early_gets_no_traceback(default_rigs):
    """`usdrig controls rig.usda | head -1`: the pipe closes, usdrig stops quietly."""
    import subprocess
    import sys

    run = subprocess.run(f"'{sys.executable}' -m usdrig controls '{default_rigs['biped'] / 'rig.usda'}' | head -1",
                         shell=True, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert run.stdout.count("\n") == 1 and "Traceback" not in run.stderr and "Error" not in run.stderr, run.stderr
