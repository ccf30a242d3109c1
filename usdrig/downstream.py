"""What switching a body part off can change: the part's downstream in the rig's read graph.

rig.isolation asks, for every body part, whether the rig without it still evaluates to its
bind pose. Rebuilding the evaluator once per part costs the whole rig per part (quadratic
in rig size). Most parts cannot see each other, though: deactivating an arm changes
nothing a second arm reads. This module finds, from USD alone, everything that a part's
prims can influence (its downstream), and packs parts whose downstreams do not overlap
into groups that can be switched off together: within a group, each joint or prim is
influenced by at most one member, so the rig without the whole group shows, on that
member's downstream, exactly what the rig without that member alone shows, and elsewhere
what the full rig shows.

The read graph over prims and joints (an edge a -> b: b's value can depend on a's):
- a prim's namespace parent -> the prim (its world follows its parent's);
- a relationship target (its prim) -> the prim owning the relationship (operators,
  constraints and driven keys read their targets), except WRITE_RELATIONSHIPS, which
  point the other way (a constraint -> the Xform it constrains, a driven key -> the Xform
  it drives); attribute connections read like relationships; UNREAD_RELATIONSHIPS (mirror
  partners, which only tools follow) are no edges;
- a joint named in a JOINT_ATTRS attribute -> the prim naming it (operators read their
  joints and the pose above them: the joint's parent joint -> that prim too), and that
  prim -> the joints of its JOINT_WRITES attributes (the joints it poses; a twist
  distribution's source and reference joints are only read);
- a parent joint -> its child joints (a child's world follows its parent's).
A constraint whose targets are joints (usdrig:targetJoints) reads them like an operator
does, and writes the Xform it constrains; no other edges exist. The graph may over-approximate (link what the evaluator ignores), which only
makes groups smaller, never a result wrong; a missing edge would make one wrong, so every
relationship counts except the mirror pairings.
"""
from __future__ import annotations

from collections import defaultdict

from pxr import Sdf, Usd, UsdSkel

from . import schema

UNREAD_RELATIONSHIPS = (schema.CONTROL_MIRROR, schema.WIDGET_MIRROR)  # pairings for tools; never evaluated
JOINT_WRITES = ("usdrig:joint", "usdrig:joints")
JOINT_ATTRS = JOINT_WRITES + ("usdrig:source", "usdrig:reference", "usdrig:targetJoints")
WRITE_RELATIONSHIPS = ("usdrig:constrained", "usdrig:driven")


def part_of(path: Sdf.Path, parts: dict[Sdf.Path, Usd.Prim]) -> Usd.Prim | None:
    """The body part whose subtree holds a path (parts do not nest), or None."""
    for prefix in path.GetPrimPath().GetPrefixes():
        if prefix in parts:
            return parts[prefix]
    return None


class ReadGraph:
    """The rig's read graph (see the module doc) over prim paths and joint indices."""

    def __init__(self, stage: Usd.Stage, skel: UsdSkel.Skeleton):
        self.edges: dict[object, set] = defaultdict(set)
        tokens = [str(t) for t in skel.GetJointsAttr().Get() or []]
        index = {t: i for i, t in enumerate(tokens)}
        topology = UsdSkel.Topology(tokens)
        parents = [topology.GetParent(i) for i in range(len(tokens))]
        for j, p in enumerate(parents):
            if p >= 0:
                self.edges[("joint", p)].add(("joint", j))
        self.referrers: dict[Sdf.Path, set[Sdf.Path]] = defaultdict(set)  # target prim -> prims pointing at it
        for prim in stage.Traverse():
            path = prim.GetPath()
            self.edges[path.GetParentPath()].add(path)
            for rel in prim.GetRelationships():
                write = rel.GetName() in WRITE_RELATIONSHIPS
                read = rel.GetName() not in UNREAD_RELATIONSHIPS
                for target in set(rel.GetTargets()) | set(rel.GetForwardedTargets()):
                    self._link(path, target.GetPrimPath(), write, read)
            for attr in prim.GetAttributes():
                for source in attr.GetConnections():
                    self._link(path, source.GetPrimPath(), False, True)
                if attr.GetName() in JOINT_ATTRS:
                    value = attr.Get()
                    for token in [value] if isinstance(value, str) else list(value or []):
                        j = index.get(str(token))
                        if j is not None:
                            if attr.GetName() in JOINT_WRITES:
                                self.edges[path].add(("joint", j))
                            self.edges[("joint", j)].add(path)
                            if parents[j] >= 0:
                                self.edges[("joint", parents[j])].add(path)

    def _link(self, owner: Sdf.Path, target: Sdf.Path, write: bool, read: bool) -> None:
        """Every pointer is recorded in referrers (what USD's validators may follow); only
        what the evaluator may follow becomes an edge."""
        self.referrers[target].add(owner)
        if write:
            self.edges[owner].add(target)
        elif read:
            self.edges[target].add(owner)

    def downstream(self, start: Sdf.Path) -> set:
        """Every node reachable from start (start included): what it can influence."""
        seen, stack = {start}, [start]
        while stack:
            for nxt in self.edges.get(stack.pop(), ()):
                if nxt not in seen:
                    seen.add(nxt)
                    stack.append(nxt)
        return seen


def joints_in(nodes: set) -> list[int]:
    return sorted(n[1] for n in nodes if isinstance(n, tuple))


def disjoint_groups(reach: dict[Sdf.Path, set]) -> list[list[Sdf.Path]]:
    """Parts packed first-fit (largest downstream first) into groups whose members'
    downstreams are pairwise disjoint."""
    groups: list[tuple[list[Sdf.Path], set]] = []
    for part in sorted(reach, key=lambda p: (-len(reach[p]), str(p))):
        nodes = reach[part]
        home = next((g for g in groups if g[1].isdisjoint(nodes)), None)
        if home is None:
            groups.append(([part], set(nodes)))
        else:
            home[0].append(part)
            home[1].update(nodes)
    return [sorted(members, key=str) for members, _ in groups]
