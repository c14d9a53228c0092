"""The body's root: the chain from the top node down to the joint that moves the body.

Many rigs have a static top node (``Reference``, ``Armature``, a scene root) whose
child (``Hips``, ``pelvis``) carries the real translation; some carry root motion on
a top bone and the pelvis under it. The profile composes every translation and
rotation along the chain each frame into the body's world position, so root
energies are right whichever node moves. The rule itself lives in the Rust core
(``fmcore::rig::root_chain``), which the streaming BVH path uses too.
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import _core
from ..motion import Skeleton, per_skeleton

__all__ = ["RootChain", "root_chain", "DOMINANT"]

#: Share of a joint's descendants its largest child must hold for the chain to step down.
DOMINANT = 0.8
_AXES = "xyz"


@dataclass(frozen=True)
class RootChain:
    """Joints from the top node to the body's root, and why the chain ends there.

    Attributes
    ----------
    joints : tuple of int
        Joint indices, top node first; the last one is the body's root.
    names : tuple of str
    """

    joints: tuple[int, ...]
    names: tuple[str, ...]

    @property
    def body_root(self) -> str:
        return self.names[-1] if self.names else ""

    def spec(self, skeleton: Skeleton) -> list[tuple[tuple[float, float, float], list[int], list[tuple[int, int]]]]:
        """The chain as the core takes it: (offset, translation column per axis or -1, rotations)."""
        out = []
        for j in self.joints:
            joint = skeleton.joints[j]
            trans = [-1, -1, -1]
            by_axis: dict[str, int] = {}
            for c in joint.columns:
                ch = skeleton.channels[c]
                if ch.kind == "translation":
                    trans[_AXES.index(ch.axis)] = c
                else:
                    by_axis[ch.axis] = c
            rot = [(_AXES.index(a.lower()), by_axis[a.lower()]) for a in joint.rotation_order if a.lower() in by_axis]
            offset = tuple(float(v) for v in (tuple(joint.offset) + (0.0, 0.0, 0.0))[:3])
            out.append((offset, trans, rot))
        return out

    def describe(self) -> str:
        """One line for ``info``: which joint carries the body and why."""
        if not self.names:
            return "no joints"
        if len(self.names) == 1:
            return f"{self.names[0]} (the top node carries the body)"
        chain = " -> ".join(self.names)
        return (
            f"{self.names[-1]} (chain {chain}: the nodes above have a single main child, so their translations "
            "and rotations are composed into the body's world position)"
        )


@per_skeleton
def root_chain(skeleton: Skeleton) -> RootChain:
    """The chain from the top node down to the body's root of ``skeleton``.

    From the top node the chain steps to the child with the largest subtree while that
    child holds at least :data:`DOMINANT` of the joint's descendants (so it stops at a
    branching point such as the pelvis) and either the joint has no translation channels
    or the child has some (so a translating root above a rotation-only chain stops there).

    Examples
    --------
    >>> from fmdistance.io.cmu import standard_skeleton
    >>> root_chain(standard_skeleton().skeleton).names
    ('root',)
    """
    joints = skeleton.joints
    parents = [-1 if j.parent is None else int(j.parent) for j in joints]
    has_t = [any(skeleton.channels[c].kind == "translation" for c in j.columns) for j in joints]
    idx = tuple(int(i) for i in _core.root_chain(parents, has_t))
    return RootChain(joints=idx, names=tuple(joints[i].name for i in idx))
