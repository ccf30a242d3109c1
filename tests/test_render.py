"""usdrig render: pictures whose known points land where they should."""
from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from conftest import run_ok, data_file
from usdrig.render import picture


def ink_near(image: np.ndarray, xy, radius: int = 4) -> bool:
    x, y = int(round(xy[0])), int(round(xy[1]))
    patch = image[max(0, y - radius):y + radius + 1, max(0, x - radius):x + radius + 1, :3]
    return bool(np.any(patch.astype(int).sum(axis=-1) < 600))


def joint(posed_world, name):
    return posed_world[name]


@pytest.mark.parametrize("plan,hand,head,hips", [("biped", "hand_L", "head_C", "hips_C"),
                                                 ("quadruped", "carpus_L", "head_C", "pelvis_C")])
@pytest.mark.parametrize("kind", ["w.usda", "rig.usda"])
def test_front_view_places_known_points(default_rigs, plan, hand, head, hips, kind):
    from usdrig import widgets

    pic = picture(default_rigs[plan] / kind, view="front", size="800x600")
    assert pic.image.shape == (600, 800, 4)
    assert (pic.image[..., :3].sum(axis=-1) < 700).sum() > 500  # something is drawn
    pos = {w["name"]: np.array(w["position"]) for w in widgets.listing(default_rigs[plan] / "w.usda")}
    to_pixel = pic.panels[0]
    hx, hy = to_pixel(pos[hand])
    px, py = to_pixel(pos[hips])
    ex, ey = to_pixel(pos[head])
    assert hx > px + 20  # the character's left is on the picture's right, seen from the front
    assert ey < py - 20  # the head is above the hips
    assert 0 <= hx < 800 and 0 <= ey < 600
    for point in (pos[hand], pos[head], pos[hips]):
        assert ink_near(pic.image, to_pixel(point)), point


def test_posed_frame_moves_the_hand(default_rigs, biped):
    biped.rotate("fk_upperarm_L", (0, 0, 60))
    biped.stage.GetSessionLayer().Export(str(default_rigs["biped"] / "posed_session.usda"))
    rest = picture(default_rigs["biped"] / "rig.usda", size="800x600")
    from pxr import Sdf

    shot = Sdf.Layer.CreateNew(str(default_rigs["biped"] / "posed_shot.usda"))
    shot.TransferContent(Sdf.Layer.FindOrOpen(str(default_rigs["biped"] / "posed_session.usda")))
    shot.subLayerPaths = ["./rig.usda"]
    shot.Save()
    posed = picture(default_rigs["biped"] / "posed_shot.usda", size="800x600")
    hand_now = biped.pos()["hand_L"]
    assert ink_near(posed.image, posed.panels[0](hand_now))
    assert not np.array_equal(rest.image, posed.image)


def test_views_sheet_strip_and_determinism(default_rigs, tmp_path, cli):
    run_ok(cli, "render", default_rigs["quadruped"] / "rig.usda", "-o", tmp_path / "a.png", "--view", "all",
           "--size", "1000x800")
    run_ok(cli, "render", default_rigs["quadruped"] / "rig.usda", "-o", tmp_path / "b.png", "--view", "all",
           "--size", "1000x800")
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    assert Image.open(tmp_path / "a.png").size == (1000, 800)
    sheet = picture(default_rigs["quadruped"] / "rig.usda", view="all", size="1000x800")
    assert len(sheet.panels) == 4
    side = picture(default_rigs["quadruped"] / "rig.usda", view="side", size="800x600")
    from usdrig import widgets

    pos = {w["name"]: np.array(w["position"]) for w in widgets.listing(default_rigs["quadruped"] / "w.usda")}
    nose, tail = side.panels[0](pos["head_end_C"]), side.panels[0](pos["tail_end_C"])
    assert nose[0] < tail[0]  # seen from its left, the dog faces the picture's left
    result = cli("render", default_rigs["biped"] / "rig.usda", "-o", tmp_path / "bad.png", "--view", "under")
    assert result.code == 2 and not (tmp_path / "bad.png").exists()


def test_frames_strip(default_rigs, tmp_path, cli):
    from pxr import Sdf

    shot = Sdf.Layer.CreateNew(str(tmp_path / "s.usda"))
    shot.subLayerPaths.append(str(default_rigs["biped"] / "rig.usda"))
    shot.Save()
    run_ok(cli, "render", tmp_path / "s.usda", "-o", tmp_path / "strip.png", "--frames", "1:25:8", "--size", "1200x400")
    assert Image.open(tmp_path / "strip.png").size == (1200, 400)
    assert picture(tmp_path / "s.usda", frames=(1, 25, 8), size="1200x400").panels.__len__() == 4
    # the strip is drawn in the view asked for: seen from the side, forward moves across the picture
    back, ahead = np.array([0.0, 1.0, 0.0]), np.array([0.0, 1.0, 0.3])
    side = picture(tmp_path / "s.usda", frames=(1, 9, 8), view="side", size="800x400").panels
    front = picture(tmp_path / "s.usda", frames=(1, 9, 8), size="800x400").panels
    assert len(side) == 2 and abs(side[1](ahead)[0] - side[1](back)[0]) > 20
    assert abs(front[1](ahead)[0] - front[1](back)[0]) < 1
    assert len(picture(tmp_path / "s.usda", frames=(1, 9, 8), view="all", size="800x800").panels) == 8


def test_mesh_silhouette(default_rigs, tmp_path):
    bare = picture(default_rigs["biped"] / "w.usda", size="600x600")
    with_mesh = picture(default_rigs["biped"] / "w.usda", size="600x600", mesh=data_file("cesiumman_body.usda"))
    grey = lambda img: (np.abs(img[..., :3].astype(int) - 217).max(axis=-1) < 3).sum()  # noqa: E731
    assert grey(with_mesh.image) > grey(bare.image) + 5000
