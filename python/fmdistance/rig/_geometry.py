"""The rest pose of a rig as points: joint positions from the offsets, children, longest chains."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..motion import Skeleton
from ._names import tree_order

__all__ = ["Tree", "tree"]


@dataclass(frozen=True)
class Tree:
    """Joint tree and rest-pose geometry of a skeleton (offsets composed from the top node, no rotations).

    Attributes
    ----------
    order : list of int
        Joints, parents first.
    children : list of list of int
    positions : ndarray of shape (n, 3)
    tips : list of ndarray
        Per joint, the absolute positions of its end sites (empty for most joints).
    reach : ndarray of shape (n,)
        The length of the longest chain from the joint down to a tip (bone lengths summed).
    far : list of int
        The joint at the end of that chain (the joint itself for a leaf).
    size : float
        The largest distance of a joint or tip from the top node (0 when every offset is 0).
    """

    order: list[int]
    children: list[list[int]]
    positions: np.ndarray
    tips: list[np.ndarray]
    reach: np.ndarray
    far: list[int]
    size: float
    links: np.ndarray  # length of each joint's offset (the bone from its parent)
    next_: list[int]  # the child on the longest chain, -1 for a leaf
    parents: list[int | None]

    def bone(self, i: int) -> float:
        """Length of the longest bone leaving joint ``i`` (to a child or an end site)."""
        p = self.positions[i]
        ends = [self.positions[c] for c in self.children[i]] + list(self.tips[i])
        return max((float(np.linalg.norm(e - p)) for e in ends), default=0.0)

    def branch(self, c: int) -> float:
        """Length of the longest chain through child ``c``, from its parent down."""
        return self.reach[c] + self.link(c)

    def link(self, c: int) -> float:
        """Length of the bone from ``c``'s parent to ``c`` (its offset)."""
        return float(self.links[c])

    def chain(self, i: int) -> list[int]:
        """The longest chain from ``i`` down to a leaf: ``[i, ..., far[i]]``."""
        out = [i]
        while self.children[out[-1]]:
            out.append(self.next_[out[-1]])
        return out

    def subtree(self, i: int) -> list[int]:
        out, stack = [], [i]
        while stack:
            j = stack.pop()
            out.append(j)
            stack.extend(self.children[j])
        return out

    def ancestors(self, i: int) -> list[int]:
        out = []
        p = self.parents[i]
        while p is not None:
            out.append(p)
            p = self.parents[p]
        return out


@lru_cache(maxsize=256)
def tree(skeleton: Skeleton) -> Tree:
    """The :class:`Tree` of a skeleton (cached)."""
    joints = skeleton.joints
    n = len(joints)
    order = tree_order(skeleton)
    children: list[list[int]] = [[] for _ in range(n)]
    for i, j in enumerate(joints):
        if j.parent is not None:
            children[j.parent].append(i)
    pos = np.zeros((n, 3))
    link = np.zeros(n)
    for i in order:
        j = joints[i]
        if j.parent is not None:
            off = np.asarray(j.offset, dtype=float)
            pos[i] = pos[j.parent] + off
            link[i] = float(np.linalg.norm(off))
    tips = [
        np.array([pos[i] + np.asarray(e, dtype=float) for e in joints[i].end_sites]).reshape(-1, 3) for i in range(n)
    ]
    reach = np.zeros(n)
    far = list(range(n))
    nxt = [-1] * n
    for i in reversed(order):
        best, best_far, best_next = 0.0, i, -1
        for c in children[i]:
            r = reach[c] + link[c]
            if best_next < 0 or r > best:
                best, best_far, best_next = r, far[c], c
        if best_next < 0 and len(tips[i]):
            best = max(float(np.linalg.norm(t - pos[i])) for t in tips[i])
        reach[i], far[i], nxt[i] = best, best_far, best_next
    pts = [pos] + [t for t in tips if len(t)]
    allp = np.vstack(pts) if pts else np.zeros((1, 3))
    size = float(np.max(np.linalg.norm(allp - pos[skeleton.root], axis=1))) if n else 0.0
    return Tree(order, children, pos, tips, reach, far, size, link, nxt, [j.parent for j in joints])
