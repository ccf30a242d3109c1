"""The bound character as export reads it through UsdSkel: the skeleton and its skinned meshes.

Everything comes from pxr's own queries: the joint order, topology and bind transforms
from UsdSkel.SkeletonQuery, each mesh's influences, geomBindTransform and skinning method
from its UsdSkel.SkinningQuery (constant influences expanded to every point, joints mapped
from the mesh's own `skel:joints` order to the skeleton's), primvars flattened by
UsdGeom.Primvar. Nothing is converted here: points are in skeleton space at bind
(geomBindTransform applied), matrices in USD's row-vector layout.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdSkel

from ..bind.mesh import fan_triangles, mesh_arrays
from ..errors import UsdrigError
from ..skeleton import DEFORM_ATTR

TWIST_TYPE = "UsdrigTwistDistribution"
TWIST_JOINTS = "usdrig:joints"


@dataclass
class Skeleton:
    prim: Usd.Prim
    tokens: list[str]
    names: list[str]  # leaf names (unique in a usdrig skeleton)
    parents: np.ndarray  # (n,) -1 for a root
    deform: np.ndarray  # (n,) bool: takes skin weight
    twist: np.ndarray  # (n,) bool: a twist joint (driven by a UsdrigTwistDistribution)
    rest: np.ndarray  # (n, 4, 4) rest locals
    bind: np.ndarray  # (n, 4, 4) bind transforms, skeleton space
    placement: np.ndarray  # (4, 4) the Skeleton prim's local-to-world at the default time
    topology: UsdSkel.Topology


@dataclass
class Mesh:
    path: str
    points: np.ndarray  # (p, 3) skeleton space at bind
    corners: np.ndarray  # (c,) the point of every face corner
    triangles: np.ndarray  # (t, 3) corner indices, front faces counter-clockwise
    normals: tuple[str, np.ndarray] | None  # (interpolation, values) in skeleton space, or None
    uvs: tuple[str, np.ndarray] | None  # (interpolation, values), or None
    joints: np.ndarray  # (p, k) skeleton joint indices
    weights: np.ndarray  # (p, k)
    faces: np.ndarray  # (c,) the face of every corner


def _find(stage: Usd.Stage, file: str) -> UsdSkel.Skeleton:
    """The character's Skeleton: the first under the default prim (else anywhere). Not the
    evaluator's lookup: importing usdrig.solve loads numba, which export never needs."""
    top = stage.GetDefaultPrim() or stage.GetPseudoRoot()
    found = next((p for p in Usd.PrimRange(top) if p.IsA(UsdSkel.Skeleton)), None)
    if found is None:
        raise UsdrigError(f"{file}: no UsdSkel Skeleton found")
    return UsdSkel.Skeleton(found)


def read_skeleton(stage: Usd.Stage, file: str) -> Skeleton:
    skel = _find(stage, file)
    where = f"{file}:{skel.GetPath()}"
    query = UsdSkel.Cache().GetSkelQuery(skel)
    if not query:
        raise UsdrigError(f"{where}: not a valid UsdSkel skeleton")
    tokens = [str(t) for t in query.GetJointOrder()]
    topology = query.GetTopology()
    ok, why = topology.Validate()
    if not tokens or not ok:
        raise UsdrigError(f"{where}: invalid joint topology ({why or 'no joints'})")
    parents = np.array([topology.GetParent(i) for i in range(len(tokens))], int)
    rest = np.array(query.ComputeJointLocalTransforms(Usd.TimeCode.Default(), True), float).reshape(-1, 4, 4)
    bind = np.array(query.GetJointWorldBindTransforms(), float).reshape(-1, 4, 4)
    if rest.shape[0] != len(tokens) or bind.shape[0] != len(tokens):
        raise UsdrigError(f"{where}: restTransforms/bindTransforms do not match the joints")
    placement = np.array(UsdGeom.XformCache().GetLocalToWorldTransform(skel.GetPrim()), float)
    for what, values in (("restTransforms", rest), ("bindTransforms", bind), ("placement", placement)):
        if not np.all(np.isfinite(values)):
            raise UsdrigError(f"{where}: {what} are not finite")
    flags = skel.GetPrim().GetAttribute(DEFORM_ATTR).Get() if skel.GetPrim().HasAttribute(DEFORM_ATTR) else None
    if flags is not None and len(flags) == len(tokens):
        deform = np.array(flags, bool)
    else:  # not a usdrig skeleton: every joint deforms
        deform = np.ones(len(tokens), bool)
    return Skeleton(skel.GetPrim(), tokens, [t.rsplit("/", 1)[-1] for t in tokens], parents, deform,
                    _twist_joints(stage, tokens), rest, bind, placement, topology)


def _twist_joints(stage: Usd.Stage, tokens: list[str]) -> np.ndarray:
    """Joints a UsdrigTwistDistribution drives (the rig's own record of its twist joints)."""
    index = {t: i for i, t in enumerate(tokens)}
    twist = np.zeros(len(tokens), bool)
    for prim in stage.Traverse():
        if prim.GetTypeName() == TWIST_TYPE and prim.HasAttribute(TWIST_JOINTS):
            for token in prim.GetAttribute(TWIST_JOINTS).Get() or []:
                if str(token) in index:
                    twist[index[str(token)]] = True
    return twist


def skinning_queries(stage: Usd.Stage, skeleton: Skeleton) -> list[UsdSkel.SkinningQuery]:
    """The skinning queries of the meshes this skeleton deforms, in stage order."""
    root = UsdSkel.Root.Find(skeleton.prim)
    if not root:
        return []
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.PrimDefaultPredicate)
    return [q for binding in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)
            if binding.GetSkeleton().GetPrim() == skeleton.prim for q in binding.GetSkinningTargets()
            if q.GetPrim().IsA(UsdGeom.Mesh) and q.HasJointInfluences()]


def read_mesh(query: UsdSkel.SkinningQuery, skeleton: Skeleton, file: str) -> Mesh:
    prim = query.GetPrim()
    where = f"{file}:{prim.GetPath()}"
    if query.GetSkinningMethod() != UsdSkel.Tokens.classicLinear:
        raise UsdrigError(f"{where}: {query.GetSkinningMethod()} skinning cannot be exported (glTF skins are "
                          f"linear blend skinning)")
    points, counts, indices = mesh_arrays(prim, file)
    mesh = UsdGeom.Mesh(prim)
    faces = np.repeat(np.arange(len(counts)), counts)
    triangles = fan_triangles(counts, np.arange(len(indices)))  # over corners
    holes = np.array(mesh.GetHoleIndicesAttr().Get() or [], int)
    if len(holes):
        triangles = triangles[~np.isin(faces[triangles[:, 0]], holes)]
    bind = np.array(query.GetGeomBindTransform(Usd.TimeCode.Default()), float)
    if (mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded) != (np.linalg.det(bind[:3, :3]) < 0):
        triangles = triangles[:, ::-1]  # glTF's front faces wind counter-clockwise
    points = points @ bind[:3, :3] + bind[3, :3]
    joints, weights = _influences(query, skeleton, len(points), where)
    normals = _normals(mesh, len(points), len(indices), len(counts), where)
    if normals is not None:  # normals transform by the inverse transpose (row vectors: n @ inv(M).T)
        normals = (normals[0], normals[1] @ np.linalg.inv(bind[:3, :3]).T)
    return Mesh(str(prim.GetPath()), points, indices, np.ascontiguousarray(triangles), normals,
                _uvs(mesh, len(points), len(indices), len(counts), where), joints, weights, faces)


def _influences(query, skeleton: Skeleton, count: int, where: str) -> tuple[np.ndarray, np.ndarray]:
    found = query.ComputeVaryingJointInfluences(count, Usd.TimeCode.Default())
    if not found or len(found[0]) == 0:
        raise UsdrigError(f"{where}: joint influences do not match the mesh's {count} points")
    k = query.GetNumInfluencesPerComponent()
    joints = np.array(found[0], int).reshape(count, k)
    weights = np.array(found[1], float).reshape(count, k)
    order = query.GetJointOrder()
    if order:  # the mesh's own joint order -> the skeleton's
        index = {t: i for i, t in enumerate(skeleton.tokens)}
        lookup = np.array([index.get(str(t), -1) for t in order], int)
        if np.any(joints >= len(lookup)):
            raise UsdrigError(f"{where}: a joint index is beyond the mesh's skel:joints")
        joints = lookup[joints]
    if np.any((joints < 0) & (weights > 0)) or np.any((joints >= len(skeleton.tokens)) & (weights > 0)):
        raise UsdrigError(f"{where}: a skin weight names a joint the skeleton does not have")
    if not np.all(np.isfinite(weights)) or np.any(weights < 0):
        raise UsdrigError(f"{where}: skin weights must be finite and not negative")
    return np.where(weights > 0, joints, 0), weights


def _checked(values, interpolation: str, points: int, corners: int, faces: int, where: str, what: str):
    """(interpolation, (m, d) values) with as many values as the interpolation needs."""
    values = np.array(values, float)
    expected = {"vertex": points, "varying": points, "faceVarying": corners, "uniform": faces, "constant": 1}
    if interpolation not in expected or len(values) != expected[interpolation]:
        raise UsdrigError(f"{where}: {what} has {len(values)} values for {interpolation} interpolation")
    if not np.all(np.isfinite(values)):
        raise UsdrigError(f"{where}: {what} are not finite")
    return ("vertex" if interpolation == "varying" else interpolation), values


def _normals(mesh: UsdGeom.Mesh, points: int, corners: int, faces: int, where: str):
    """primvars:normals where authored (it wins over `normals`, as in USD), else `normals`."""
    primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("normals")
    if primvar and primvar.HasValue():
        return _checked(primvar.ComputeFlattened(Usd.TimeCode.Default()), primvar.GetInterpolation(), points,
                        corners, faces, where, "primvars:normals")
    attr = mesh.GetNormalsAttr()
    if not attr.HasValue():
        return None
    return _checked(attr.Get(Usd.TimeCode.Default()), mesh.GetNormalsInterpolation(), points, corners, faces,
                    where, "normals")


def _uvs(mesh: UsdGeom.Mesh, points: int, corners: int, faces: int, where: str):
    """The texture coordinates: primvars:st, else the first texCoord2f primvar by name."""
    candidates = sorted((p for p in UsdGeom.PrimvarsAPI(mesh).GetPrimvars() if p.HasValue()
                         and p.GetTypeName() in (Sdf.ValueTypeNames.TexCoord2fArray, Sdf.ValueTypeNames.TexCoord2dArray,
                                                 Sdf.ValueTypeNames.TexCoord2hArray, Sdf.ValueTypeNames.Float2Array)
                         and (p.GetTypeName() != Sdf.ValueTypeNames.Float2Array or p.GetPrimvarName() == "st")),
                        key=lambda p: (p.GetPrimvarName() != "st", str(p.GetPrimvarName())))
    if not candidates:
        return None
    primvar = candidates[0]
    return _checked(primvar.ComputeFlattened(Usd.TimeCode.Default()), primvar.GetInterpolation(), points, corners,
                    faces, where, f"primvars:{primvar.GetPrimvarName()}")
