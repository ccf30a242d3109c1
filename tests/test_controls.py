"""`usdrig controls` lists every control and attribute; the attributes document themselves in USD."""
from __future__ import annotations

import inspect
import json
import subprocess
import sys

import pytest
from pxr import Sdf, Usd

from conftest import run_ok
from usdrig import schema
from usdrig.layerstack import layers_of_build


def controls_in_layer(layer: Sdf.Layer) -> dict[str, Sdf.PrimSpec]:
    """The control prim specs a build's controls layer holds, read with Sdf alone."""
    found, stack = {}, list(layer.rootPrims)
    while stack:
        spec = stack.pop()
        if spec.HasInfo("apiSchemas") and schema.CONTROL_API in spec.GetInfo("apiSchemas").GetAddedOrExplicitItems():
            found[spec.name] = spec
        stack.extend(spec.nameChildren)
    return found


@pytest.mark.parametrize("plan", ["biped", "quadruped"])
def test_controls_lists_every_control_the_layers_contain(default_rigs, cli, plan):
    rig = default_rigs[plan] / "rig.usda"
    listed = {c["name"]: c for c in json.loads(run_ok(cli, "controls", rig, "--format", "json").out)["controls"]}
    layer = Sdf.Layer.FindOrOpen(str(layers_of_build(rig)["controls"]))  # held while its specs are read
    specs = controls_in_layer(layer)
    assert listed.keys() == specs.keys() and len(listed) > 40
    n_attrs = 0
    for name, spec in specs.items():
        entry = listed[name]
        props = {p.name: p for p in spec.properties}
        assert entry["path"] == str(spec.path)
        assert (entry["part"], entry["side"], entry["purpose"]) == tuple(
            props[k].default for k in (schema.CONTROL_PART, schema.CONTROL_SIDE, schema.CONTROL_ROLE))
        order = props["xformOpOrder"].default if "xformOpOrder" in props else []  # settings have no ops
        ops = [str(op) for op in order if not op.startswith("!invert!")]
        rotate = [op for op in ops if op.startswith("xformOp:rotate")]
        assert entry["rotationOrder"] == (rotate[0].removeprefix("xformOp:rotate") if rotate else None)
        assert entry["channels"] == [c for c in props[schema.CONTROL_CHANNELS].default if c.startswith("xformOp:")]
        attrs = {k: p for k, p in props.items() if k.startswith(schema.ATTR_NAMESPACE)}
        assert sorted(a["attr"] for a in entry["attributes"]) == sorted(attrs)
        for a in entry["attributes"]:
            limits = attrs[a["attr"]].GetInfo("limits")["hard"]
            assert (a["default"], a["min"], a["max"]) == (attrs[a["attr"]].default, limits["minimum"],
                                                          limits["maximum"])
            assert a["doc"].strip() and "\n" not in a["doc"] and len(a["doc"]) < 120, (name, a)
            assert a["group"] and a["doc"] == attrs[a["attr"]].documentation
            n_attrs += 1
    assert n_attrs > (60 if plan == "biped" else 25)


def test_controls_of_one_part_and_the_text_format(default_rigs, cli):
    rig = default_rigs["biped"] / "rig.usda"
    rows = json.loads(run_ok(cli, "controls", rig, "--format", "json", "--part", "hand_L").out)["controls"]
    assert {r["part"] for r in rows} == {"hand_L"} and len(rows) == 20  # the settings and 19 finger controls
    settings = next(r for r in rows if r["name"] == "settings_hand_L")
    assert [a["name"] for a in settings["attributes"]][:3] == ["curl", "thumbCurl", "scrunch"]
    assert settings["mirror"] == "settings_hand_R" and settings["attributes"][0]["group"] == "Hand"
    text = run_ok(cli, "controls", rig, "--part", "leg_L").out.splitlines()
    foot = text.index(next(line for line in text if line.startswith("ik_foot_L ")))
    assert text[foot].split()[1:4] == ["leg_L", "L", "ik_goal"] and "rotateZXY" in text[foot]
    follow = next(line for line in text[foot + 1:] if line.split()[0] == "followBody")
    assert follow.startswith("    ") and follow.split()[1:4] == ["0..1", "default", "0"] and "body control" in follow
    assert sum(not line.startswith(" ") for line in text) == len(json.loads(run_ok(
        cli, "controls", rig, "--format", "json", "--part", "leg_L").out)["controls"])
    result = cli("controls", rig, "--part", "tail_C")
    assert result.code == 2 and result.out == "" and result.err.count("\n") == 1
    assert "no part 'tail_C' (parts: arm_L, arm_R," in result.err
    result = cli("controls", default_rigs["biped"] / "w.usda")
    assert result.code == 2 and "no usdrig controls" in result.err and result.err.count("\n") == 1
    for args, message in (((rig.with_name("nope.usda"),), "nope.usda"), ((rig, "--format", "xml"), "--format")):
        result = cli("controls", *args)
        assert result.code == 2 and message in result.err and result.err.count("\n") == 1 and result.out == ""


def test_mirror_signs_listed(default_rigs, cli):
    rows = json.loads(run_ok(cli, "controls", default_rigs["quadruped"] / "rig.usda", "--format", "json",
                             "--part", "tail_C").out)["controls"]
    wave = next(a for r in rows for a in r["attributes"] if a["name"] == "wave")
    assert wave["mirrorSign"] == -1.0


PLAIN_PXR = """
import json, sys
from pxr import Usd
stage = Usd.Stage.Open(sys.argv[1])
out = {}
for prim in stage.Traverse():
    if "UsdrigControlAPI" in prim.GetPrimTypeInfo().GetAppliedAPISchemas():
        for attr in prim.GetAttributes():
            if attr.GetName().startswith("usdrig:attr:"):
                out[str(attr.GetPath())] = [attr.GetDocumentation(), attr.GetDisplayGroup(),
                                            "UsdrigControlAPI" in prim.GetAppliedSchemas()]
print(json.dumps(out))
"""


def test_attribute_docs_and_groups_show_without_usdrig(default_rigs):
    """What usdview and DCCs read: `documentation` and `displayGroup` metadata, in a process
    that has never heard of usdrig (whose registry then drops UsdrigControlAPI)."""
    result = subprocess.run([sys.executable, "-c", PLAIN_PXR, str(default_rigs["biped"] / "rig.usda")],
                            capture_output=True, text=True, check=True)
    found = json.loads(result.stdout)
    assert len(found) > 60
    for path, (doc, group, registered) in found.items():
        assert doc and group, path
        assert not registered  # GetAppliedSchemas drops an unregistered schema: has_api must not use it
    assert found[next(p for p in found if p.endswith("settings_hand_L.usdrig:attr:curl"))][1] == "Hand"
    assert found[next(p for p in found if p.endswith("ik_hand_L.usdrig:attr:followChest"))][1] == "Space"


def test_has_api_sees_schemas_the_registry_does_not_know():
    stage = Usd.Stage.CreateInMemory()
    prim = stage.DefinePrim("/A", "Xform")
    prim.AddAppliedSchema(schema.CONTROL_API)
    prim.AddAppliedSchema("UsdrigFutureAPI")  # as an older usdrig (or a plain pxr process) meets a newer rig
    assert "UsdrigFutureAPI" not in prim.GetAppliedSchemas()
    assert schema.has_api(prim, "UsdrigFutureAPI") and schema.has_api(prim, schema.CONTROL_API)
    assert not schema.has_api(prim, schema.PART_API)


def test_every_new_attribute_needs_a_doc():
    """A part that adds an attribute without a doc fails every build (and so this suite)."""
    from usdrig import controls
    from usdrig.rig import PartContext

    doc = inspect.signature(PartContext.attr).parameters["doc"]
    assert doc.kind is inspect.Parameter.KEYWORD_ONLY and doc.default is inspect.Parameter.empty
    layer = Sdf.Layer.CreateAnonymous()
    prim = Sdf.CreatePrimInLayer(layer, "/A")
    with pytest.raises(ValueError, match="'curl' needs a one-line doc"):
        controls.add_attribute(prim, "curl", 0.0, -180.0, 180.0, " \n ", "Hand")
    attr = controls.add_attribute(prim, "curl", 0.0, -180.0, 180.0, "Curls\n the fingers.", "Hand")
    assert (attr.documentation, attr.displayGroup) == ("Curls the fingers.", "Hand")
