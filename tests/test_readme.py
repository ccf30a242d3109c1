"""The README's shot example is real: it loads over a built rig, animates and bakes."""
from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
from pxr import Usd

from conftest import run_ok
from usdrig.solve import Evaluator

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_shot_example_bakes(default_rigs, tmp_path, cli):
    block = re.search(r"```usda\n(.*?)```", README.read_text(), re.S).group(1)
    for f in default_rigs["biped"].glob("rig*.usda"):
        shutil.copy(f, tmp_path / f.name)
    (tmp_path / "shot.usda").write_text(block)
    evaluator = Evaluator(Usd.Stage.Open(str(tmp_path / "shot.usda")))
    world = evaluator.evaluate([1.0, 24.0]).world
    ankle = evaluator.rig.tokens.index(next(t for t in evaluator.rig.tokens if t.endswith("ankle_L")))
    assert world[1, ankle, 3, 1] > world[0, ankle, 3, 1] + 0.1  # foot raised and rolled at 24
    run_ok(cli, "bake", tmp_path / "shot.usda", "-o", tmp_path / "shot.anim.usda", "--quiet")
    assert (tmp_path / "shot.anim.usda").is_file()
    assert np.all(np.isfinite(world))
