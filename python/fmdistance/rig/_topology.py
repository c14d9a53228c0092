"""Canonical joints from the shape of the tree and the rest pose, for joints whose names say nothing.

The rule, on the rest pose (offsets composed from the top node):

1. A *hub* is a joint where at least three substantial branches leave (each at least a fifth
   of the longest one there and 5% of the rig's size). The **hips** are the first hub below the
   top node (single-child joints above it, such as a static ``Reference`` node, are the root
   too); the branch of the hips that holds another hub is the **spine**, that hub is the
   **chest**; the two other branches of the hips most alike in length and direction are the
   **legs**. At the chest, the branch that rises most along hips -> chest is the **neck**, the
   two others most alike in length and most opposite in direction are the **arms**.
2. Each limb is its longest chain from the hub to a tip. A leg's **ankle** is its first joint
   (the third or later) whose bone turns away from the vertical (more than 45 degrees from the
   hips -> chest line); an arm's **wrist** is its first joint (the third or later) where fingers
   branch, or, without fingers, whose bone is less than half the arm's longest one. When there
   are at least three joints before it and the first bone is short (under 0.6 of the longest
   for a leg, 0.8 for an arm), that first joint is the girdle (``lhipjoint``, ``lclavicle``);
   the next is the thigh / upper arm, and the knee / elbow is the joint nearest the middle of
   the path to the ankle / wrist (55% of it for the elbow); joints in between are summed with
   the bone they lie on (twist bones). After the ankle comes the toe; after a wrist without
   fingers, the hand. Where fingers branch at the wrist, the branch that leaves the line of the
   forearm most is the thumb; a single other branch is the hand and its fingers (CMU), and of
   several, the one nearest the thumb is the index finger (``lfingers``). Branches off a limb
   above the ankle / wrist join the bone they leave; below, they are toes or fingers without a
   canonical joint.
3. The spine's joints from the hips to the chest fill ``lowerback``, ``upperback``, ``thorax``
   (spread evenly, as for names); the neck chain's joints below the head fill ``lowerneck``,
   ``upperneck``; the neck chain rises from the chest as far as it goes up, and the **head** is
   its last joint (its parent when the last is an end joint without a bone or rotation).
4. **Left and right** come from the side of the offsets: the lateral axis is the one the joints
   whose names give a side point to (when some do); otherwise ``up x forward`` (right-handed
   axes), where up is hips -> chest and forward the direction the feet point in the rest pose;
   otherwise +X (left in Y-up and Z-up conventions alike).

It fails, with the reason, when there is no such hips hub, chest, pair of legs or arms, when the
rest pose has no lengths, or when the legs do not run opposite the spine (within 60 degrees):
such a rig is not a standing human (a quadruped's spine is level with its legs).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..motion import Skeleton
from ._geometry import Tree, tree

__all__ = ["TopologyMap", "map_by_topology"]

_MIN_SHARE = 0.2  # of the longest branch at a hub
_MIN_SIZE = 0.05  # of the rig's size
_LEG_TURN = np.cos(np.radians(45.0))
_MAX_LEG_SPINE_COS = np.cos(np.radians(120.0))


@dataclass
class TopologyMap:
    """What the topology rule found.

    Attributes
    ----------
    ok : bool
        Whether it found a human body (hips, chest, two legs, two arms, a neck).
    reason : str
        Why not, or a summary of what was found.
    canonical : dict
        Joint index -> canonical joint.
    region : dict
        Joint index -> (part, side) for every joint on or below the body's chains (side None on the trunk).
    """

    ok: bool
    reason: str
    canonical: dict[int, str] = field(default_factory=dict)
    region: dict[int, tuple[str, str | None]] = field(default_factory=dict)


def _unit(v: np.ndarray) -> np.ndarray | None:
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else None


def _significant(t: Tree, i: int) -> list[int]:
    kids = t.children[i]
    if not kids:
        return []
    longest = max(t.branch(c) for c in kids)
    return [c for c in kids if t.branch(c) >= max(_MIN_SHARE * longest, _MIN_SIZE * t.size) and t.branch(c) > 0]


def _is_hub(t: Tree, i: int) -> bool:
    return len(_significant(t, i)) >= 3


def _tip(t: Tree, i: int) -> np.ndarray:
    """The far end of the longest chain below ``i`` (its last joint's end site if it has one)."""
    f = t.far[i]
    if len(t.tips[f]):
        return t.tips[f][int(np.argmax(np.linalg.norm(t.tips[f] - t.positions[f], axis=1)))]
    return t.positions[f]


def _pair(t: Tree, origin: int, cands: list[int], *, opposite: bool) -> tuple[int, int] | None:
    """The two branches most alike in length and (legs) direction or (arms) most opposite."""
    best, best_score = None, np.inf
    o = t.positions[origin]
    for a in range(len(cands)):
        for b in range(a + 1, len(cands)):
            ca, cb = cands[a], cands[b]
            la, lb = t.branch(ca), t.branch(cb)
            da, db = _unit(_tip(t, ca) - o), _unit(_tip(t, cb) - o)
            if da is None or db is None:
                continue
            cos = float(da @ db)
            score = abs(la - lb) / max(la, lb) + 0.5 * ((1 + cos) if opposite else (1 - cos))
            if score < best_score:
                best, best_score = (ca, cb), score
    return best


def _spread(joints: list[int], slots: list[str]) -> dict[int, str]:
    n, s = len(joints), len(slots)
    if not n:
        return {}
    if n == 1:
        return {joints[0]: slots[0]}
    return {j: slots[int(round(i * (s - 1) / (n - 1)))] for i, j in enumerate(joints)}


def _middle(t: Tree, chain: list[int], start: int, stop: int, at: float) -> int | None:
    """Index in ``chain`` (start < k < stop) of the joint nearest ``at`` of the path start -> stop."""
    if stop - start < 2:
        return None
    steps = [float(np.linalg.norm(t.positions[chain[k + 1]] - t.positions[chain[k]])) for k in range(start, stop)]
    total = sum(steps)
    if total <= 0:
        return start + 1
    acc = np.cumsum(steps)[:-1] / total  # fraction at chain[start + 1], ..., chain[stop - 1]
    return start + 1 + int(np.argmin(np.abs(acc - at)))


def _bone_vec(t: Tree, chain: list[int], k: int) -> np.ndarray:
    if k + 1 < len(chain):
        return t.positions[chain[k + 1]] - t.positions[chain[k]]
    j = chain[k]
    if len(t.tips[j]):
        return t.tips[j].mean(axis=0) - t.positions[j]
    return np.zeros(3)


def _cos(a: np.ndarray, b: np.ndarray) -> float:
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    return float(a @ b / (na * nb)) if na > 0 and nb > 0 else 1.0


def _branches(t: Tree, j: int, nxt: int | None) -> list[int]:
    """Children of ``j`` that branch off, leaving out end joints that lie on the bone to ``nxt`` (twist bones)."""
    out = []
    for c in t.children[j]:
        if c != nxt and nxt is not None and not t.children[c]:
            a, b, p = t.positions[j], t.positions[nxt], t.positions[c]
            ab = b - a
            L2 = float(ab @ ab)
            if L2 > 0:
                u = float((p - a) @ ab) / L2
                if 0.0 <= u <= 1.0 and np.linalg.norm(p - (a + u * ab)) <= 0.1 * np.sqrt(L2):
                    continue
        out.append(c)
    return out


def _limb(
    t: Tree, chain: list[int], side: str, up: np.ndarray, kind: str
) -> tuple[dict[int, str], dict[int, int], int | None]:
    """Canonical joints of one limb chain; also, per chain index, the index whose bone it lies on,
    and the index of the ankle / wrist."""
    s = "l" if side == "left" else "r"
    lengths = [float(np.linalg.norm(_bone_vec(t, chain, k))) for k in range(len(chain))]
    end: int | None = None
    if kind == "leg":
        for k in range(2, len(chain)):
            d = _unit(_bone_vec(t, chain, k))
            if d is not None and abs(float(d @ up)) < _LEG_TURN:
                end = k
                break
        girdle_ratio, mid_at, names = 0.6, 0.5, ("hipjoint", "femur", "tibia", "foot", "toes")
    else:
        for k in range(2, len(chain)):
            if len(_branches(t, chain[k], chain[k + 1] if k + 1 < len(chain) else None)) >= 2:
                end = k
                break
        if end is None:
            for k in range(2, len(chain)):
                if lengths[k] < 0.5 * max(lengths[:k]):
                    end = k
                    break
        girdle_ratio, mid_at, names = 0.8, 0.55, ("clavicle", "humerus", "radius", "wrist", "hand")
    if end is None and len(chain) >= 3:
        end = len(chain) - 1
    stop = end if end is not None else len(chain)
    out: dict[int, str] = {}
    owner: dict[int, int] = {}
    first = 0
    # a girdle: a first bone short next to the one after it, or short and bent against it (a bone split
    # in two, as Rigify's thigh.L / thigh.L.001, runs straight on)
    b0, b1 = _bone_vec(t, chain, 0), _bone_vec(t, chain, 1)
    bent = float(np.degrees(np.arccos(np.clip(_cos(b0, b1), -1, 1)))) > 10.0
    if stop >= 3 and (
        lengths[0] < girdle_ratio * lengths[1] or (bent and lengths[0] < girdle_ratio * max(lengths[1:stop]))
    ):
        out[0] = s + names[0]
        owner[0] = 0
        first = 1
    mid = _middle(t, chain, first, stop, mid_at) if end is not None else (first + 1 if stop > first + 1 else None)
    for k in range(first, stop):
        main = first if mid is None or k < mid else mid
        owner[k] = main
        out[main] = s + (names[1] if main == first else names[2])
    if end is not None:
        out[end] = s + names[3]
        owner[end] = end
        fingers = kind == "arm" and len(t.children[chain[end]]) >= 2
        if end + 1 < len(chain) and not fingers:
            nxt = chain[end + 1]
            if t.children[nxt] or t.bone(nxt) > 0:
                out[end + 1] = s + names[4]
                owner[end + 1] = end + 1
    return out, owner, end


def _fingers(t: Tree, wrist: int, elbow: int, s: str) -> dict[int, str]:
    """Thumb, hand and index finger below a wrist where fingers branch: the thumb is the branch that
    leaves the line of the forearm most; with one other branch, its first joints are the hand and the
    fingers (CMU), with several, the first joint of the one nearest the thumb is the index finger."""
    kids = [c for c in _branches(t, wrist, None) if t.branch(c) > 0]
    if len(kids) < 2:
        return {}
    along = _unit(t.positions[wrist] - t.positions[elbow])
    if along is None:
        return {}
    dirs = {c: _unit(_tip(t, c) - t.positions[wrist]) for c in kids}
    if any(d is None for d in dirs.values()):
        return {}
    thumb = min(kids, key=lambda c: float(dirs[c] @ along))  # type: ignore[operator]
    out = {thumb: s + "thumb"}
    others = [c for c in kids if c != thumb]
    if len(others) == 1:
        chain = t.chain(others[0])
        out[chain[0]] = s + "hand"
        if len(chain) > 1:
            out[chain[1]] = s + "fingers"
    else:
        index = min(others, key=lambda c: float(np.linalg.norm(_tip(t, c) - _tip(t, thumb))))
        out[index] = s + "fingers"
    return out


def map_by_topology(skeleton: Skeleton, side_hints: dict[int, str] | None = None) -> TopologyMap:
    """Finds the hips, spine, chest, legs, arms, neck and head from the tree (module documentation).

    Parameters
    ----------
    skeleton : Skeleton
    side_hints : dict, optional
        Joint index -> ``"left"``/``"right"`` for joints whose names give a side: they decide which
        lateral direction is left.

    Returns
    -------
    TopologyMap
    """
    t = tree(skeleton)
    n = len(skeleton.joints)
    if n == 0 or t.size <= 0:
        return TopologyMap(False, "the rest pose has no bone lengths (every offset is 0)")
    # 1. the hips: the first hub below the top node
    hips = skeleton.root
    above: list[int] = []
    while not _is_hub(t, hips):
        sig = _significant(t, hips)
        if len(sig) != 1:
            return TopologyMap(False, "no joint where two legs and a spine branch (a hub of three limbs)")
        above.append(hips)
        hips = sig[0]
    branches = _significant(t, hips)
    with_hub = [c for c in branches if any(_is_hub(t, j) for j in t.subtree(c))]
    if not with_hub:
        return TopologyMap(False, "no chest above the hips (a joint where two arms and a neck branch)")
    spine_child = max(with_hub, key=lambda c: len(t.subtree(c)))
    legs = _pair(t, hips, [c for c in branches if c != spine_child], opposite=False)
    if legs is None:
        return TopologyMap(False, "fewer than two legs at the hips")
    # the chest: the first hub up the spine
    spine = [spine_child]
    while not _is_hub(t, spine[-1]):
        nxt = [c for c in t.children[spine[-1]] if any(_is_hub(t, j) for j in t.subtree(c))]
        spine.append(nxt[0])
    chest = spine[-1]
    up = _unit(t.positions[chest] - t.positions[hips])
    if up is None:
        return TopologyMap(False, "the hips and the chest are at the same place in the rest pose")
    leg_dirs = [_unit(_tip(t, c) - t.positions[hips]) for c in legs]
    if any(d is None for d in leg_dirs):
        return TopologyMap(False, "a leg has no length in the rest pose")
    leg_dir = _unit(sum(leg_dirs))  # type: ignore[arg-type]
    angle = float(np.degrees(np.arccos(np.clip(leg_dir @ up, -1, 1)))) if leg_dir is not None else 180.0
    if angle < 45.0:
        return TopologyMap(False, f"the rest pose is not upright (the legs run at {angle:.0f} degrees to the spine)")
    if leg_dir is not None and float(leg_dir @ up) > _MAX_LEG_SPINE_COS:
        return TopologyMap(
            False,
            f"the legs run at {angle:.0f} degrees to the spine in the rest pose, not opposite it: not a standing "
            "human (a quadruped?)",
        )
    at_chest = _significant(t, chest)
    neck_child = max(at_chest, key=lambda c: float(_unit(_tip(t, c) - t.positions[chest]) @ up)
                     if _unit(_tip(t, c) - t.positions[chest]) is not None else -2.0)  # fmt: skip
    arms = _pair(t, chest, [c for c in at_chest if c != neck_child], opposite=True)
    if arms is None:
        return TopologyMap(False, "fewer than two arms at the chest")
    # 4. left and right
    lateral = None
    if side_hints:
        acc = np.zeros(3)
        for j, side in side_hints.items():
            acc += (1.0 if side == "left" else -1.0) * (t.positions[j] - t.positions[hips])
        lateral = _unit(acc - (acc @ up) * up)
    if lateral is None:
        fwd = sum((_tip(t, c) - t.positions[c]) for c in legs)
        fwd = fwd - (fwd @ up) * up
        if np.linalg.norm(fwd) > 0.05 * min(t.branch(c) for c in legs):
            lateral = _unit(np.cross(up, fwd))
    if lateral is None:
        x = np.array([1.0, 0.0, 0.0])
        lateral = _unit(x - (x @ up) * up) if abs(float(x @ up)) < 0.9 else np.array([0.0, 0.0, 1.0])
    assert lateral is not None

    def sides(pair: tuple[int, int], origin: int) -> dict[int, str]:
        a, b = pair
        da = float((t.positions[a] + _tip(t, a) - 2 * t.positions[origin]) @ lateral)
        db = float((t.positions[b] + _tip(t, b) - 2 * t.positions[origin]) @ lateral)
        return {a: "left", b: "right"} if da >= db else {a: "right", b: "left"}

    canonical: dict[int, str] = {}
    region: dict[int, tuple[str, str | None]] = {}
    for j in [*above, hips]:
        canonical[j] = "root"
        region[j] = ("pelvis", None)
    for j, slot in _spread(spine, ["lowerback", "upperback", "thorax"]).items():
        canonical[j] = slot
        region[j] = ("spine", None)
    for kind, pair, origin in (("leg", legs, hips), ("arm", arms, chest)):
        for c, side in sides(pair, origin).items():
            chain = t.chain(c)
            names, owner, end = _limb(t, chain, side, up, kind)
            below = "toe" if kind == "leg" else "finger"
            for k, j in enumerate(chain):
                main = names.get(owner.get(k, -1))
                if main is not None:
                    canonical[j] = main
                above_end = end is None or k <= end
                region[j] = (kind if above_end else below, side)
                rest = set(t.subtree(chain[k + 1])) if k + 1 < len(chain) else set()
                for d in t.subtree(j):
                    if d == j or d in rest:
                        continue
                    if end is None or k < end:  # a branch off the bone: a twist bone (or a prop) on it
                        if main is not None:
                            canonical[d] = main
                        region[d] = (kind, side)
                    else:
                        region[d] = (below, side)
            if kind == "arm" and end is not None and end >= 1:
                canonical.update(_fingers(t, chain[end], chain[end - 1], "l" if side == "left" else "r"))
    neck_chain = [neck_child]
    while True:  # up the neck while it rises (a jaw or the eyes hang below the top of the head)
        here = t.positions[neck_chain[-1]]
        kids = [c for c in t.children[neck_chain[-1]] if float((_tip(t, c) - here) @ up) > 0]
        if not kids:
            break
        neck_chain.append(max(kids, key=lambda c: float(_tip(t, c) @ up)))
    last = neck_chain[-1]
    skel_last = skeleton.joints[last]
    head_k = len(neck_chain) - 1
    if head_k >= 1 and (not skel_last.rotation_order or t.bone(last) <= 0):
        head_k -= 1
    for j, slot in _spread(neck_chain[:head_k], ["lowerneck", "upperneck"]).items():
        canonical[j] = slot
    canonical[neck_chain[head_k]] = "head"
    for k, j in enumerate(neck_chain):
        region[j] = ("neck" if k < head_k else "head", None)
    for j in neck_chain:
        for d in t.subtree(j):
            region.setdefault(d, ("face", None))
    canonical = {j: c for j, c in canonical.items() if c}
    found = (
        f"hips {skeleton.joints[hips].name!r}, chest {skeleton.joints[chest].name!r}, "
        f"head {skeleton.joints[neck_chain[head_k]].name!r}, legs and arms from the chains below them"
    )
    return TopologyMap(True, found, canonical, region)
