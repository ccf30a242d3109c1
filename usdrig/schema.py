"""Register the usdrig schema plugin at import and name its tokens in one place.

Registration must happen before any stage is opened: prim definitions are built when the
schema registry is first used, and a plugin registered later silently adds nothing.
"""
from pxr import Plug, Usd

from .resources import schemas_dir

Plug.Registry().RegisterPlugins(str(schemas_dir()))

WIDGET_API = "UsdrigWidgetAPI"
PART_API = "UsdrigPartAPI"

WIDGET_NAME = "usdrig:widget:name"
WIDGET_PART = "usdrig:widget:part"
WIDGET_PART_TYPE = "usdrig:widget:partType"
WIDGET_SIDE = "usdrig:widget:side"
WIDGET_KIND = "usdrig:widget:kind"
WIDGET_MIRROR = "usdrig:widget:mirror"
WIDGET_BEND = "usdrig:widget:bendDirection"

CONTROL_API = "UsdrigControlAPI"
CONTROL_ROLE = "usdrig:control:role"
CONTROL_PART = "usdrig:control:part"
CONTROL_SIDE = "usdrig:control:side"
CONTROL_SHAPE = "usdrig:control:shape"
CONTROL_CHANNELS = "usdrig:control:channels"
MIRROR_SIGN = "usdrig:mirrorSign"  # attribute customData key path (usdrig.mirrorSign): -1 flips in a mirror
CONTROL_MIRROR = "usdrig:control:mirror"
ATTR_NAMESPACE = "usdrig:attr:"

OPERATOR_TYPES = ("UsdrigFkDriver", "UsdrigTwoBoneIk", "UsdrigSplineIk", "UsdrigConstraint",
                  "UsdrigDrivenKey", "UsdrigTwistDistribution")

PART_TYPE = "usdrig:part:type"
PART_SIDE = "usdrig:part:side"
PART_JOINTS = "usdrig:part:joints"
PART_SKELETON = "usdrig:part:skeleton"


def is_registered() -> bool:
    """True when the schema registry knows our API schemas (checked by tests)."""
    return Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(WIDGET_API) is not None


def has_api(prim: Usd.Prim, api_name: str) -> bool:
    """Applied-schema test that also works where the schema is not registered.

    Usd.Prim.GetAppliedSchemas (and HasAPI) list only the schemas the registry knows:
    without our plugin (another process, a DCC, a rig of a newer usdrig with an API this
    one lacks) they drop UsdrigControlAPI and every control vanishes. The prim type info
    keeps the composed apiSchemas list as authored, known or not."""
    return api_name in prim.GetPrimTypeInfo().GetAppliedAPISchemas()
