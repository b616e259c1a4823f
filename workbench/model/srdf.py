"""An SRDF's planning groups, resolved against the URDF's joint tree (a leaf: XML only, no pinocchio).

A group is a ``<chain base_link tip_link/>`` (the joints from base to tip), ``<joint name/>`` entries, ``<link
name/>`` entries (each link's parent joint) and ``<group name/>`` subgroups, as MoveIt reads them. Only movable
joints (revolute, continuous, prismatic) are the group's joints; fixed joints carry no coordinate.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from workbench.errors import RobotError

MOVABLE = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class UrdfTree:
    joints: dict[str, tuple[str, str, str]]  # name -> (type, parent link, child link), in file order
    links: tuple[str, ...]
    mimic: dict[str, tuple[str, float, float]]  # joint -> (master joint, multiplier, offset)

    @property
    def root(self) -> str:
        children = {child for _, _, child in self.joints.values()}
        roots = [link for link in self.links if link not in children]
        return roots[0] if roots else (self.links[0] if self.links else "")

    def parent_joint(self, link: str) -> str | None:
        for name, (_, _, child) in self.joints.items():
            if child == link:
                return name
        return None

    def movable(self, names) -> list[str]:
        return [n for n in names if self.joints[n][0] in MOVABLE]

    def tree_order(self) -> dict[str, int]:
        """Joint -> its position in a depth-first walk from the root, a link's child joints by name (urdfdom keeps
        them in a sorted map): the order in which pinocchio numbers the joints of the model it builds."""
        children: dict[str, list[str]] = {}
        for name, (_, parent, _) in self.joints.items():
            children.setdefault(parent, []).append(name)
        order: dict[str, int] = {}
        stack = [self.root]
        seen: set[str] = set()
        while stack:
            link = stack.pop()
            if link in seen:
                continue
            seen.add(link)
            order[f"\0{link}"] = len(order)  # links in walk order; joints take their child link's place
            for name in sorted(children.get(link, []), reverse=True):
                stack.append(self.joints[name][2])
        return {name: order.get(f"\0{child}", len(order)) for name, (_, _, child) in self.joints.items()}


@dataclass(frozen=True)
class Group:
    name: str
    joints: tuple[str, ...]  # movable joints, root to tip
    tip_link: str | None  # the chain's tip, else the child link of the last joint
    description: str


def read_urdf_tree(urdf_path: str | Path, text: str | None = None) -> UrdfTree:
    try:
        root = ET.fromstring(text) if text is not None else ET.parse(urdf_path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise RobotError(f"cannot read URDF {urdf_path}: {exc}") from None
    joints: dict[str, tuple[str, str, str]] = {}
    mimic: dict[str, tuple[str, float, float]] = {}
    for el in root.iter("joint"):
        name, kind = el.get("name"), el.get("type", "")
        parent, child = el.find("parent"), el.find("child")
        if name is None or parent is None or child is None:
            continue  # a transmission's <joint> reference, not a kinematic joint
        joints[name] = (kind, parent.get("link", ""), child.get("link", ""))
        m = el.find("mimic")
        if m is not None and m.get("joint"):
            try:
                mimic[name] = (m.get("joint", ""), float(m.get("multiplier", "1")), float(m.get("offset", "0")))
            except ValueError:
                raise RobotError(f"{urdf_path}: joint {name!r}: mimic multiplier/offset is not a number") from None
    links = tuple(el.get("name", "") for el in root.findall("link"))
    return UrdfTree(joints, links, mimic)


def read_group(srdf_path: str | Path, group: str, tree: UrdfTree, urdf_path: str | Path) -> Group:
    """The movable joints of SRDF group ``group`` (RobotError naming the file and the name otherwise)."""
    try:
        root = ET.parse(srdf_path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise RobotError(f"cannot read SRDF {srdf_path}: {exc}") from None
    groups = {el.get("name"): el for el in root.findall("group")}
    if group not in groups:
        raise RobotError(f"{srdf_path}: no group {group!r} (groups: {', '.join(g for g in groups if g) or 'none'})")

    def resolve(name: str, seen: tuple[str, ...]) -> tuple[list[str], str | None, list[str]]:
        if name in seen:
            raise RobotError(f"{srdf_path}: group {name!r} includes itself")
        if name not in groups:
            raise RobotError(f"{srdf_path}: group {seen[-1]!r} names a subgroup {name!r} that does not exist")
        joints: list[str] = []
        tip: str | None = None
        what: list[str] = []
        for el in groups[name]:
            if el.tag == "chain":
                base, tip_link = el.get("base_link", ""), el.get("tip_link", "")
                for link in (base, tip_link):
                    if link not in tree.links:
                        raise RobotError(f"{srdf_path}: group {name!r}: chain link {link!r} is not a link of "
                                         f"{urdf_path}")
                chain, link = [], tip_link
                while link != base:
                    j = tree.parent_joint(link)
                    if j is None or j in chain:
                        raise RobotError(f"{srdf_path}: group {name!r}: {tip_link!r} does not descend from "
                                         f"{base!r} in {urdf_path}")
                    chain.append(j)
                    link = tree.joints[j][1]
                joints += reversed(chain)
                tip = tip_link
                what.append(f"chain {base} -> {tip_link}")
            elif el.tag == "joint":
                j = el.get("name", "")
                if j not in tree.joints:
                    raise RobotError(f"{srdf_path}: group {name!r}: joint {j!r} is not a joint of {urdf_path}")
                joints.append(j)
                what.append(f"joint {j}")
            elif el.tag == "link":
                link = el.get("name", "")
                if link not in tree.links:
                    raise RobotError(f"{srdf_path}: group {name!r}: link {link!r} is not a link of {urdf_path}")
                j = tree.parent_joint(link)
                if j is not None:
                    joints.append(j)
                what.append(f"link {link}")
            elif el.tag == "group":
                sub, sub_tip, sub_what = resolve(el.get("name", ""), seen + (name,))
                joints += sub
                tip = sub_tip or tip
                what.append(f"group {el.get('name')} ({', '.join(sub_what)})")
        return joints, tip, what

    joints, tip, what = resolve(group, ())
    order = tree.tree_order()
    # The model's joint order, whatever the order of the group's entries (start and goal follow it).
    movable = sorted(dict.fromkeys(tree.movable(joints)), key=lambda j: order.get(j, len(order)))
    if not movable:
        raise RobotError(f"{srdf_path}: group {group!r} has no movable joint")
    if tip is None:
        tip = tree.joints[movable[-1]][2]  # the child link of the deepest joint
    return Group(group, tuple(movable), tip, f"SRDF group {group!r} ({', '.join(what)}) in {srdf_path}")
