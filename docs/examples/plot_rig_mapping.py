"""
Map a rig's joints to the body
==============================

The body-part and per-joint feature sets (3, 4, 29, 31) compare takes of different rigs through a
joint map: which of the 31 CMU joints each joint of a rig plays (:func:`fmdistance.rig.map_rig`).
Here a generated BVH take is written under Mixamo-style joint names; the map places each joint by its
name, and the figure draws the rest pose coloured by body part, each joint named by its canonical
joint. ``fmdistance info FILE`` prints the same map.
"""

import dataclasses
import tempfile
from pathlib import Path

import fmdistance
import matplotlib.pyplot as plt
from fmdistance.datasets import synthetic
from fmdistance.io.writers import write_bvh
from fmdistance.kinematics import forward_kinematics
from fmdistance.rig import map_rig

# CMU joint names -> Mixamo's, for the joints Mixamo has; the others get names that say nothing
MIXAMO = {
    "root": "Hips", "lfemur": "LeftUpLeg", "ltibia": "LeftLeg", "lfoot": "LeftFoot", "ltoes": "LeftToeBase",
    "rfemur": "RightUpLeg", "rtibia": "RightLeg", "rfoot": "RightFoot", "rtoes": "RightToeBase",
    "lowerback": "Spine", "upperback": "Spine1", "thorax": "Spine2", "lowerneck": "Neck", "head": "Head",
    "lclavicle": "LeftShoulder", "lhumerus": "LeftArm", "lradius": "LeftForeArm", "lhand": "LeftHand",
    "rclavicle": "RightShoulder", "rhumerus": "RightArm", "rradius": "RightForeArm", "rhand": "RightHand",
}
motion = synthetic.make_motion("walk", seed=7, glitches=False)
names = {j.name: "mixamorig:" + MIXAMO.get(j.name, f"bone_{i:03d}") for i, j in enumerate(motion.skeleton.joints)}
skeleton = dataclasses.replace(
    motion.skeleton,
    joints=tuple(dataclasses.replace(j, name=names[j.name]) for j in motion.skeleton.joints),
    channels=tuple(dataclasses.replace(c, joint=names[c.joint]) for c in motion.skeleton.channels),
)
path = Path(tempfile.mkdtemp()) / "walk_mixamo.bvh"
write_bvh(path, dataclasses.replace(motion, skeleton=skeleton))

rig = fmdistance.read(path)
table = map_rig(rig.skeleton).to_frame()
print(table[["joint", "canonical", "side", "part", "source"]].to_string(index=False))

# the first frame's pose, drawn from the front, each joint coloured by its body part
poses = forward_kinematics(rig)
xyz = poses.positions[0]
parts = dict(zip(table["joint"], table["part"].fillna("not placed"), strict=True))
canonical = dict(zip(table["joint"], table["canonical"].fillna(""), strict=True))
kinds = sorted({str(v) for v in parts.values()})
colour = {k: plt.get_cmap("tab20")(i) for i, k in enumerate(kinds)}
fig, ax = plt.subplots(figsize=(6, 7), layout="constrained")
for i, parent in enumerate(poses.parents):
    if parent >= 0:
        ax.plot(xyz[[parent, i], 0], xyz[[parent, i], 1], color="0.6", lw=1.5, zorder=1)
for i, name in enumerate(poses.names[: poses.n_joints]):
    part = str(parts.get(name))
    ax.scatter(xyz[i, 0], xyz[i, 1], color=colour[part], s=30, zorder=2, label=part)
    if canonical.get(name):
        ax.annotate(str(canonical[name]), xyz[i, :2], fontsize=6, xytext=(4, 2), textcoords="offset points")
handles, labels = ax.get_legend_handles_labels()
unique = dict(zip(labels, handles, strict=True))
ax.legend(unique.values(), unique.keys(), fontsize=7, loc="lower right")
ax.set_aspect("equal")
ax.set(title="a Mixamo-named rig: canonical joint and body part of each joint", xlabel="x", ylabel="y")
