"""Rigs of the usual conventions, built in code and written as BVH text, for the rig-layer tests.

Every humanoid rig here is the same body in a T-pose (centimetres, Y up, facing +Z, its left at +X)
under another convention's joint names and hierarchy; each joint is tagged with the *role* it plays,
and :data:`EXPECTED` says which canonical (CMU) joint each role should map to. Motions are smooth
sinusoids per channel, so the same seed gives the same motion to every role on every rig.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# role -> rest position (left side; the right side mirrors x)
_POS = {
    "top": (0, 0, 0),
    "hips": (0, 100, 0),
    "spine0": (0, 110, 0),
    "spine1": (0, 122, 0),
    "spine2": (0, 134, 0),
    "neck": (0, 150, 0),
    "neck1": (0, 155, 0),
    "head": (0, 160, 0),
    "headtop": (0, 178, 0),
    "jaw": (0, 158, 6),
    "L.hip": (9, 95, 0),
    "L.up": (9, 95, 0),
    "L.leg": (9, 52, 0),
    "L.foot": (9, 8, 0),
    "L.toe": (9, 0, 14),
    "L.toeend": (9, 0, 20),
    "L.clav": (3, 145, 0),
    "L.arm": (17, 145, 0),
    "L.fore": (45, 145, 0),
    "L.hand": (70, 145, 0),
    "L.palm": (75, 145, 0),
    "L.thumb1": (73, 143, 4),
    "L.thumb2": (76, 142, 7),
    "L.index1": (79, 145, 2),
    "L.index2": (83, 145, 2),
    "L.middle1": (79, 145, 0),
    "L.middle2": (84, 145, 0),
}

#: role -> canonical joint every convention should give it (None: no canonical joint)
EXPECTED = {
    "top": "root",
    "hips": "root",
    "spine0": "lowerback",
    "spine1": "upperback",
    "spine2": "thorax",
    "neck": "lowerneck",
    "neck1": "upperneck",
    "head": "head",
    "headtop": None,
    "jaw": None,
    "L.hip": "lhipjoint",
    "L.up": "lfemur",
    "L.leg": "ltibia",
    "L.foot": "lfoot",
    "L.toe": "ltoes",
    "L.toeend": None,
    "L.clav": "lclavicle",
    "L.arm": "lhumerus",
    "L.fore": "lradius",
    "L.hand": "lwrist",
    "L.palm": "lhand",
    "L.thumb1": "lthumb",
    "L.thumb2": None,
    "L.index1": "lfingers",
    "L.index2": None,
    "L.middle1": None,
    "L.middle2": None,
}
for _r in list(_POS):
    if _r.startswith("L."):
        x, y, z = _POS[_r]
        _POS["R." + _r[2:]] = (-x, y, z)
        c = EXPECTED[_r]
        EXPECTED["R." + _r[2:]] = None if c is None else "r" + c[1:]


def position(role: str) -> np.ndarray:
    return np.array(_POS[role.split("#")[0]], dtype=float)


@dataclass(frozen=True)
class RigJoint:
    name: str
    role: str  # a key of EXPECTED ("L.up#twist" for a twist bone on the thigh, "x" for props)
    parent: str | None
    channels: str = "ZXY"  # rotation channels; "" for none


def sided(template: list[tuple[str, str, str | None]], left: str, right: str) -> list[tuple[str, str, str | None]]:
    """Expands entries with ``{s}`` in name, role and parent to both sides (``{S}`` = L/R role prefix)."""
    out = []
    for name, role, parent in template:
        if "{s}" in name or "{S}" in role:
            for s, S in ((left, "L"), (right, "R")):
                out.append(
                    (name.format(s=s), role.format(S=S), parent.format(s=s) if parent is not None else None)
                )
        else:
            out.append((name, role, parent))
    return out


def _joints(spec: list[tuple[str, str, str | None]], *, static_top: bool = False) -> list[RigJoint]:
    out = []
    for k, (name, role, parent) in enumerate(spec):
        channels = "" if (static_top and k == 0) or role.endswith("end") or role == "headtop" else "ZXY"
        out.append(RigJoint(name, role, parent, channels))
    return out


MIXAMO = _joints(
    [("mixamorig:Hips", "hips", None)]
    + [("mixamorig:Spine", "spine0", "mixamorig:Hips"), ("mixamorig:Spine1", "spine1", "mixamorig:Spine"),
       ("mixamorig:Spine2", "spine2", "mixamorig:Spine1"), ("mixamorig:Neck", "neck", "mixamorig:Spine2"),
       ("mixamorig:Head", "head", "mixamorig:Neck"), ("mixamorig:HeadTop_End", "headtop", "mixamorig:Head")]
    + sided(
        [
            ("mixamorig:{s}Shoulder", "{S}.clav", "mixamorig:Spine2"),
            ("mixamorig:{s}Arm", "{S}.arm", "mixamorig:{s}Shoulder"),
            ("mixamorig:{s}ForeArm", "{S}.fore", "mixamorig:{s}Arm"),
            ("mixamorig:{s}Hand", "{S}.hand", "mixamorig:{s}ForeArm"),
            ("mixamorig:{s}HandThumb1", "{S}.thumb1", "mixamorig:{s}Hand"),
            ("mixamorig:{s}HandThumb2", "{S}.thumb2", "mixamorig:{s}HandThumb1"),
            ("mixamorig:{s}HandIndex1", "{S}.index1", "mixamorig:{s}Hand"),
            ("mixamorig:{s}HandIndex2", "{S}.index2", "mixamorig:{s}HandIndex1"),
            ("mixamorig:{s}HandMiddle1", "{S}.middle1", "mixamorig:{s}Hand"),
            ("mixamorig:{s}HandMiddle2", "{S}.middle2", "mixamorig:{s}HandMiddle1"),
            ("mixamorig:{s}UpLeg", "{S}.up", "mixamorig:Hips"),
            ("mixamorig:{s}Leg", "{S}.leg", "mixamorig:{s}UpLeg"),
            ("mixamorig:{s}Foot", "{S}.foot", "mixamorig:{s}Leg"),
            ("mixamorig:{s}ToeBase", "{S}.toe", "mixamorig:{s}Foot"),
        ],
        "Left",
        "Right",
    )
)  # fmt: skip

BIPED = _joints(
    [("Bip01", "top", None), ("Bip01 Pelvis", "hips", "Bip01"), ("Bip01 Spine", "spine0", "Bip01 Pelvis"),
     ("Bip01 Spine1", "spine1", "Bip01 Spine"), ("Bip01 Spine2", "spine2", "Bip01 Spine1"),
     ("Bip01 Neck", "neck", "Bip01 Spine2"), ("Bip01 Head", "head", "Bip01 Neck"),
     ("Bip01 HeadNub", "headtop", "Bip01 Head")]
    + sided(
        [
            ("Bip01 {s} Clavicle", "{S}.clav", "Bip01 Neck"),
            ("Bip01 {s} UpperArm", "{S}.arm", "Bip01 {s} Clavicle"),
            ("Bip01 {s} Forearm", "{S}.fore", "Bip01 {s} UpperArm"),
            ("Bip01 {s} Hand", "{S}.hand", "Bip01 {s} Forearm"),
            ("Bip01 {s} Finger0", "{S}.thumb1", "Bip01 {s} Hand"),
            ("Bip01 {s} Finger01", "{S}.thumb2", "Bip01 {s} Finger0"),
            ("Bip01 {s} Finger1", "{S}.index1", "Bip01 {s} Hand"),
            ("Bip01 {s} Finger11", "{S}.index2", "Bip01 {s} Finger1"),
            ("Bip01 {s} Thigh", "{S}.up", "Bip01 Pelvis"),
            ("Bip01 {s} Calf", "{S}.leg", "Bip01 {s} Thigh"),
            ("Bip01 {s} Foot", "{S}.foot", "Bip01 {s} Calf"),
            ("Bip01 {s} Toe0", "{S}.toe", "Bip01 {s} Foot"),
            ("Bip01 {s} Toe0Nub", "{S}.toeend", "Bip01 {s} Toe0"),
        ],
        "L",
        "R",
    ),
    static_top=True,
)  # fmt: skip

SMPL = _joints(
    [("pelvis", "hips", None)]
    + sided([("{s}_hip", "{S}.up", "pelvis")], "left", "right")
    + [("spine1", "spine0", "pelvis")]
    + sided([("{s}_knee", "{S}.leg", "{s}_hip")], "left", "right")
    + [("spine2", "spine1", "spine1")]
    + sided([("{s}_ankle", "{S}.foot", "{s}_knee")], "left", "right")
    + [("spine3", "spine2", "spine2")]
    + sided([("{s}_foot", "{S}.toe", "{s}_ankle")], "left", "right")
    + [("neck", "neck", "spine3")]
    + sided([("{s}_collar", "{S}.clav", "spine3")], "left", "right")
    + [("head", "head", "neck")]
    + sided([("{s}_shoulder", "{S}.arm", "{s}_collar"), ("{s}_elbow", "{S}.fore", "{s}_shoulder"),
             ("{s}_wrist", "{S}.hand", "{s}_elbow"), ("{s}_hand", "{S}.palm", "{s}_wrist")], "left", "right")
)  # fmt: skip

HUMANIK = _joints(
    [("Character1_Reference", "top", None), ("Character1_Hips", "hips", "Character1_Reference"),
     ("Character1_Spine", "spine0", "Character1_Hips"), ("Character1_Spine1", "spine1", "Character1_Spine"),
     ("Character1_Spine2", "spine2", "Character1_Spine1"), ("Character1_Neck", "neck", "Character1_Spine2"),
     ("Character1_Head", "head", "Character1_Neck")]
    + sided(
        [
            ("Character1_{s}Shoulder", "{S}.clav", "Character1_Spine2"),
            ("Character1_{s}Arm", "{S}.arm", "Character1_{s}Shoulder"),
            ("Character1_{s}ArmRoll", "{S}.arm#twist", "Character1_{s}Arm"),
            ("Character1_{s}ForeArm", "{S}.fore", "Character1_{s}Arm"),
            ("Character1_{s}ForeArmRoll", "{S}.fore#twist", "Character1_{s}ForeArm"),
            ("Character1_{s}Hand", "{S}.hand", "Character1_{s}ForeArm"),
            ("Character1_{s}HandThumb1", "{S}.thumb1", "Character1_{s}Hand"),
            ("Character1_{s}HandIndex1", "{S}.index1", "Character1_{s}Hand"),
            ("Character1_{s}UpLeg", "{S}.up", "Character1_Hips"),
            ("Character1_{s}UpLegRoll", "{S}.up#twist", "Character1_{s}UpLeg"),
            ("Character1_{s}Leg", "{S}.leg", "Character1_{s}UpLeg"),
            ("Character1_{s}Foot", "{S}.foot", "Character1_{s}Leg"),
            ("Character1_{s}ToeBase", "{S}.toe", "Character1_{s}Foot"),
        ],
        "Left",
        "Right",
    ),
    static_top=True,
)  # fmt: skip

UNREAL = _joints(
    [("root", "top", None), ("pelvis", "hips", "root"), ("spine_01", "spine0", "pelvis"),
     ("spine_02", "spine1", "spine_01"), ("spine_03", "spine2", "spine_02"), ("neck_01", "neck", "spine_03"),
     ("head", "head", "neck_01"), ("ik_hand_root", "x", "root")]
    + sided(
        [
            ("clavicle_{s}", "{S}.clav", "spine_03"),
            ("upperarm_{s}", "{S}.arm", "clavicle_{s}"),
            ("upperarm_twist_01_{s}", "{S}.arm#twist", "upperarm_{s}"),
            ("lowerarm_{s}", "{S}.fore", "upperarm_{s}"),
            ("lowerarm_twist_01_{s}", "{S}.fore#twist", "lowerarm_{s}"),
            ("hand_{s}", "{S}.hand", "lowerarm_{s}"),
            ("thumb_01_{s}", "{S}.thumb1", "hand_{s}"),
            ("thumb_02_{s}", "{S}.thumb2", "thumb_01_{s}"),
            ("index_01_{s}", "{S}.index1", "hand_{s}"),
            ("index_02_{s}", "{S}.index2", "index_01_{s}"),
            ("thigh_{s}", "{S}.up", "pelvis"),
            ("thigh_twist_01_{s}", "{S}.up#twist", "thigh_{s}"),
            ("calf_{s}", "{S}.leg", "thigh_{s}"),
            ("foot_{s}", "{S}.foot", "calf_{s}"),
            ("ball_{s}", "{S}.toe", "foot_{s}"),
        ],
        "l",
        "r",
    ),
    static_top=True,
)  # fmt: skip

UNITY = _joints(
    [("Hips", "hips", None), ("Spine", "spine0", "Hips"), ("Chest", "spine1", "Spine"),
     ("UpperChest", "spine2", "Chest"), ("Neck", "neck", "UpperChest"), ("Head", "head", "Neck"),
     ("Jaw", "jaw", "Head")]
    + sided(
        [
            ("{s}Shoulder", "{S}.clav", "UpperChest"),
            ("{s}UpperArm", "{S}.arm", "{s}Shoulder"),
            ("{s}LowerArm", "{S}.fore", "{s}UpperArm"),
            ("{s}Hand", "{S}.hand", "{s}LowerArm"),
            ("{s}ThumbProximal", "{S}.thumb1", "{s}Hand"),
            ("{s}ThumbIntermediate", "{S}.thumb2", "{s}ThumbProximal"),
            ("{s}IndexProximal", "{S}.index1", "{s}Hand"),
            ("{s}IndexIntermediate", "{S}.index2", "{s}IndexProximal"),
            ("{s}UpperLeg", "{S}.up", "Hips"),
            ("{s}LowerLeg", "{S}.leg", "{s}UpperLeg"),
            ("{s}Foot", "{S}.foot", "{s}LowerLeg"),
            ("{s}Toes", "{S}.toe", "{s}Foot"),
        ],
        "Left",
        "Right",
    )
)  # fmt: skip

# Blender Rigify deform bones: split thighs and shins, the neck and head named as spine bones; Z up
RIGIFY = _joints(
    [("DEF-spine", "hips", None), ("DEF-spine.001", "spine0", "DEF-spine"),
     ("DEF-spine.002", "spine1", "DEF-spine.001"), ("DEF-spine.003", "spine2", "DEF-spine.002"),
     ("DEF-spine.004", "neck", "DEF-spine.003"), ("DEF-spine.005", "neck1", "DEF-spine.004"),
     ("DEF-spine.006", "head", "DEF-spine.005"), ("DEF-breast.L", "x", "DEF-spine.003")]
    + sided(
        [
            ("DEF-shoulder.{s}", "{S}.clav", "DEF-spine.003"),
            ("DEF-upper_arm.{s}", "{S}.arm", "DEF-shoulder.{s}"),
            ("DEF-forearm.{s}", "{S}.fore", "DEF-upper_arm.{s}"),
            ("DEF-hand.{s}", "{S}.hand", "DEF-forearm.{s}"),
            ("DEF-thumb.01.{s}", "{S}.thumb1", "DEF-hand.{s}"),
            ("DEF-f_index.01.{s}", "{S}.index1", "DEF-hand.{s}"),
            ("DEF-thigh.{s}", "{S}.up", "DEF-spine"),
            ("DEF-thigh.{s}.001", "{S}.up#twist", "DEF-thigh.{s}"),
            ("DEF-shin.{s}", "{S}.leg", "DEF-thigh.{s}.001"),
            ("DEF-foot.{s}", "{S}.foot", "DEF-shin.{s}"),
            ("DEF-toe.{s}", "{S}.toe", "DEF-foot.{s}"),
        ],
        "L",
        "R",
    )
)  # fmt: skip

# 'UpperArm_L'-style suffixes (e.g. the Bandai-Namco research motion data set)
SUFFIX = _joints(
    [("Hips", "hips", None), ("Spine", "spine0", "Hips"), ("Chest", "spine2", "Spine"), ("Neck", "neck", "Chest"),
     ("Head", "head", "Neck")]
    + sided(
        [
            ("Shoulder_{s}", "{S}.clav", "Chest"),
            ("UpperArm_{s}", "{S}.arm", "Shoulder_{s}"),
            ("LowerArm_{s}", "{S}.fore", "UpperArm_{s}"),
            ("Hand_{s}", "{S}.hand", "LowerArm_{s}"),
            ("UpperLeg_{s}", "{S}.up", "Hips"),
            ("LowerLeg_{s}", "{S}.leg", "UpperLeg_{s}"),
            ("Foot_{s}", "{S}.foot", "LowerLeg_{s}"),
            ("Toes_{s}", "{S}.toe", "Foot_{s}"),
        ],
        "L",
        "R",
    )
)  # fmt: skip


def scrambled(rig: list[RigJoint]) -> list[RigJoint]:
    """The same rig with names that say nothing ('j00', 'j01', ...)."""
    names = {j.name: f"j{k:02d}" for k, j in enumerate(rig)}
    return [RigJoint(names[j.name], j.role, names.get(j.parent) if j.parent else None, j.channels) for j in rig]


CONVENTIONS = {
    "mixamo": MIXAMO,
    "biped": BIPED,
    "smpl": SMPL,
    "humanik": HUMANIK,
    "unreal": UNREAL,
    "unity": UNITY,
    "rigify": RIGIFY,
    "suffix": SUFFIX,
}
Z_UP = {"rigify"}


def _to_axes(v: np.ndarray, z_up: bool) -> np.ndarray:
    return np.array([v[0], -v[2], v[1]]) if z_up else v


def bvh_text(
    rig: list[RigJoint],
    *,
    seed: int = 0,
    frames: int = 120,
    fps: float = 60.0,
    z_up: bool = False,
    positions: dict[str, np.ndarray] | None = None,
    scale: float = 1.0,
    motion_of=None,
) -> str:
    """BVH text of a rig: offsets from the roles' rest positions, sinusoidal rotations.

    ``motion_of(role, axis, t)`` gives a channel's values (degrees) over time ``t``; by default every
    role gets its own sinusoids (seeded by role and axis, so rigs share motions role by role).
    """
    by_name = {j.name: j for j in rig}
    kids: dict[str | None, list[RigJoint]] = {}
    for j in rig:
        kids.setdefault(j.parent, []).append(j)

    def pos(j: RigJoint) -> np.ndarray:
        if positions is not None and j.name in positions:
            return np.asarray(positions[j.name], dtype=float)
        p = position(j.role) if j.role.split("#")[0] in _POS else None
        if p is None:  # a prop or an unknown role: a little off its parent
            p = pos(by_name[j.parent]) + np.array([0.0, 3.0, 3.0]) if j.parent else np.zeros(3)
        if "#twist" in j.role:  # half way down its bone: before its own child, or beside its parent's
            parent = by_name[j.parent]
            own = [c for c in kids.get(j.name, []) if "#" not in c.role]
            beside = [c for c in kids.get(parent.name, []) if "#" not in c.role and c.role != "x"]
            p = (pos(parent) + pos((own or beside)[0])) / 2
        return p

    t = np.arange(frames) / fps
    if motion_of is None:

        def motion_of(role: str, axis: str, tt: np.ndarray) -> np.ndarray:
            rng = np.random.default_rng([seed, sum(map(ord, role.split("#")[0])) * 7 + ord(axis)])
            amp, f, ph = rng.uniform(5, 30), rng.uniform(0.3, 2.0), rng.uniform(0, 2 * math.pi)
            return amp * np.sin(2 * math.pi * f * tt + ph)

    lines = ["HIERARCHY"]
    columns: list[np.ndarray] = []

    def emit(j: RigJoint, depth: int) -> None:
        ind = "  " * depth
        off = pos(j) - (pos(by_name[j.parent]) if j.parent else np.zeros(3))
        off = _to_axes(off, z_up) * scale
        lines.append(f"{ind}{'ROOT' if j.parent is None else 'JOINT'} {j.name}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}  OFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}")
        chans = []
        if j.parent is None:
            chans = ["Xposition", "Yposition", "Zposition"]
            for a in "xyz":
                walk = 40 * t if a == "z" else 3 * np.sin(2 * math.pi * 1.1 * t + ord(a))
                columns.append(((pos(j)[1] if a == "y" else 0.0) + walk) * scale)
        chans += [f"{a}rotation" for a in j.channels]
        for a in j.channels:
            columns.append(motion_of(j.name if j.role == "x" else j.role, a.lower(), t))
        if chans:
            lines.append(f"{ind}  CHANNELS {len(chans)} {' '.join(chans)}")
        children = kids.get(j.name, [])
        for c in children:
            emit(c, depth + 1)
        if not children:
            if j.role.endswith(("toe", "toeend")):
                end = _to_axes(np.array([0.0, 0.0, 4.0]), z_up) * scale
            elif np.linalg.norm(off) > 0:
                end = off / np.linalg.norm(off) * 5.0 * scale
            else:
                end = _to_axes(np.array([0.0, 5.0, 0.0]), z_up) * scale
            lines.append(f"{ind}  End Site")
            lines.append(f"{ind}  {{")
            lines.append(f"{ind}    OFFSET {end[0]:.6f} {end[1]:.6f} {end[2]:.6f}")
            lines.append(f"{ind}  }}")
        lines.append(f"{ind}}}")

    emit(kids[None][0], 0)
    data = np.column_stack(columns) if columns else np.zeros((frames, 0))
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {1.0 / fps:.8f}"]
    lines += [" ".join(f"{v:.5f}" for v in row) for row in data]
    return "\n".join(lines) + "\n"


def write_rig(path: Path, rig: list[RigJoint], **kw) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(bvh_text(rig, **kw))
    return path


# ---------------------------------------------------------------------------------------------------------------
# bodies that are not human

def crab() -> tuple[list[RigJoint], dict[str, np.ndarray]]:
    """A crab: a carapace with eight legs, two claws (pincers of two fingers) and two eye stalks."""
    joints = [RigJoint("Carapace", "x", None)]
    pos = {"Carapace": np.array([0.0, 10.0, 0.0])}
    for side, sx in (("L", 1.0), ("R", -1.0)):
        for k in range(4):
            z = -6.0 + 4.0 * k
            base = f"Leg{k + 1}_{side}"
            chain = [(base, (sx * 8, 10, z)), (f"{base}_Knee", (sx * 16, 13, z)), (f"{base}_Claw", (sx * 22, 0, z))]
            parent = "Carapace"
            for name, p in chain:
                joints.append(RigJoint(name, "x", parent))
                pos[name] = np.array(p, dtype=float)
                parent = name
        arm = [(f"Cheliped_{side}", (sx * 6, 11, 8)), (f"Cheliped_{side}_Mid", (sx * 12, 12, 16))]
        parent = "Carapace"
        for name, p in arm:
            joints.append(RigJoint(name, "x", parent))
            pos[name] = np.array(p, dtype=float)
            parent = name
        for finger, dy in (("Pincer", 1.0), ("Dactyl", -1.0)):
            name = f"{finger}_{side}"
            joints.append(RigJoint(name, "x", f"Cheliped_{side}_Mid"))
            pos[name] = np.array((sx * 14, 12 + dy, 21), dtype=float)
        joints.append(RigJoint(f"EyeStalk_{side}", "x", "Carapace"))
        pos[f"EyeStalk_{side}"] = np.array((sx * 2, 12, 9), dtype=float)
    return joints, pos


def quadruped(names: str = "nonsense") -> tuple[list[RigJoint], dict[str, np.ndarray]]:
    """A dog: level spine from the pelvis to the chest, four legs hanging down, a neck and head forward,
    a tail. ``names``: ``"nonsense"`` or ``"biped"`` (3ds Max Biped names, the front legs as arms)."""
    layout = [
        ("pelvis", None, (0, 60, -30)),
        ("spine0", "pelvis", (0, 62, -15)),
        ("spine1", "spine0", (0, 63, 0)),
        ("chest", "spine1", (0, 63, 15)),
        ("neck", "chest", (0, 70, 25)),
        ("head", "neck", (0, 75, 35)),
        ("tail", "pelvis", (0, 62, -45)),
    ]
    for s, sx in (("L", 1.0), ("R", -1.0)):
        layout += [
            (f"{s}hip", "pelvis", (sx * 8, 55, -30)), (f"{s}knee", f"{s}hip", (sx * 8, 30, -28)),
            (f"{s}ankle", f"{s}knee", (sx * 8, 5, -32)), (f"{s}toe", f"{s}ankle", (sx * 8, 0, -27)),
            (f"{s}clav", "chest", (sx * 4, 60, 16)), (f"{s}shoulder", f"{s}clav", (sx * 8, 55, 16)),
            (f"{s}elbow", f"{s}shoulder", (sx * 8, 30, 16)), (f"{s}wrist", f"{s}elbow", (sx * 8, 5, 16)),
            (f"{s}paw", f"{s}wrist", (sx * 8, 0, 21)),
        ]  # fmt: skip
    biped = {"pelvis": "Bip01 Pelvis", "spine0": "Bip01 Spine", "spine1": "Bip01 Spine1", "chest": "Bip01 Spine2",
             "neck": "Bip01 Neck", "head": "Bip01 Head", "tail": "Bip01 Tail"}  # fmt: skip
    for s in "LR":
        biped |= {f"{s}hip": f"Bip01 {s} Thigh", f"{s}knee": f"Bip01 {s} Calf", f"{s}ankle": f"Bip01 {s} Foot",
                  f"{s}toe": f"Bip01 {s} Toe0", f"{s}clav": f"Bip01 {s} Clavicle",
                  f"{s}shoulder": f"Bip01 {s} UpperArm", f"{s}elbow": f"Bip01 {s} Forearm",
                  f"{s}wrist": f"Bip01 {s} Hand", f"{s}paw": f"Bip01 {s} Finger0"}  # fmt: skip
    rename = {k: (biped[k] if names == "biped" else f"b{i:02d}") for i, (k, _p, _x) in enumerate(layout)}
    joints = [RigJoint(rename[k], "x", rename[p] if p else None) for k, p, _x in layout]
    pos = {rename[k]: np.array(x, dtype=float) for k, _p, x in layout}
    return joints, pos
