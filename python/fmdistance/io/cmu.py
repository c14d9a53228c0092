"""The standard CMU 31-bone ASF layout, for AMC files that come without their ASF.

Bone names, degrees of freedom and hierarchy are those of every CMU subject;
directions and lengths are generic round values of an adult (ASF units), and
all bone axes are zero. Energies do not depend on either; playback would.
"""

from __future__ import annotations

from functools import cache

from .asf import AsfSkeleton, parse_asf

# name, parent, direction, length, dof
BONES: tuple[tuple[str, str, tuple[float, float, float], float, str], ...] = (
    ("lhipjoint", "root", (0.66, -0.71, 0.24), 2.5, ""),
    ("lfemur", "lhipjoint", (0.34, -0.94, 0.0), 7.6, "rx ry rz"),
    ("ltibia", "lfemur", (0.34, -0.94, 0.0), 7.3, "rx"),
    ("lfoot", "ltibia", (0.09, -0.24, 0.97), 2.2, "rx rz"),
    ("ltoes", "lfoot", (0.0, 0.0, 1.0), 1.1, "rx"),
    ("rhipjoint", "root", (-0.65, -0.72, 0.25), 2.5, ""),
    ("rfemur", "rhipjoint", (-0.34, -0.94, 0.0), 7.6, "rx ry rz"),
    ("rtibia", "rfemur", (-0.34, -0.94, 0.0), 7.3, "rx"),
    ("rfoot", "rtibia", (-0.09, -0.24, 0.97), 2.2, "rx rz"),
    ("rtoes", "rfoot", (0.0, 0.0, 1.0), 1.1, "rx"),
    ("lowerback", "root", (0.0, 1.0, -0.05), 2.1, "rx ry rz"),
    ("upperback", "lowerback", (0.0, 1.0, 0.0), 2.1, "rx ry rz"),
    ("thorax", "upperback", (0.0, 1.0, 0.0), 2.1, "rx ry rz"),
    ("lowerneck", "thorax", (0.0, 1.0, 0.05), 1.6, "rx ry rz"),
    ("upperneck", "lowerneck", (0.0, 1.0, -0.05), 1.6, "rx ry rz"),
    ("head", "upperneck", (0.0, 1.0, 0.0), 1.6, "rx ry rz"),
    ("lclavicle", "thorax", (0.97, 0.24, 0.0), 3.6, "ry rz"),
    ("lhumerus", "lclavicle", (1.0, 0.0, 0.0), 5.0, "rx ry rz"),
    ("lradius", "lhumerus", (1.0, 0.0, 0.0), 3.4, "rx"),
    ("lwrist", "lradius", (1.0, 0.0, 0.0), 1.7, "ry"),
    ("lhand", "lwrist", (1.0, 0.0, 0.0), 0.7, "rx rz"),
    ("lfingers", "lhand", (1.0, 0.0, 0.0), 0.5, "rx"),
    ("lthumb", "lwrist", (0.71, 0.0, 0.71), 0.8, "rx rz"),
    ("rclavicle", "thorax", (-0.97, 0.24, 0.0), 3.6, "ry rz"),
    ("rhumerus", "rclavicle", (-1.0, 0.0, 0.0), 5.0, "rx ry rz"),
    ("rradius", "rhumerus", (-1.0, 0.0, 0.0), 3.4, "rx"),
    ("rwrist", "rradius", (-1.0, 0.0, 0.0), 1.7, "ry"),
    ("rhand", "rwrist", (-1.0, 0.0, 0.0), 0.7, "rx rz"),
    ("rfingers", "rhand", (-1.0, 0.0, 0.0), 0.5, "rx"),
    ("rthumb", "rwrist", (-0.71, 0.0, 0.71), 0.8, "rx rz"),
)


def asf_text(
    bones=BONES, *, name: str = "cmu-standard", length: float = 0.45, axes: dict[str, tuple] | None = None
) -> str:
    """ASF text for a bone table like :data:`BONES` (root order TX TY TZ RX RY RZ, axis XYZ)."""
    axes = axes or {}
    out = [
        "# ASF written by fmdistance",
        ":version 1.10",
        f":name {name}",
        ":units",
        "  mass 1.0",
        f"  length {length:g}",
        "  angle deg",
        ":documentation",
        "  generated skeleton",
        ":root",
        "  order TX TY TZ RX RY RZ",
        "  axis XYZ",
        "  position 0 0 0",
        "  orientation 0 0 0",
        ":bonedata",
    ]
    for i, (bone, _parent, direction, blen, dof) in enumerate(bones, start=1):
        ax = axes.get(bone, (0.0, 0.0, 0.0))
        out += [
            "  begin",
            f"    id {i}",
            f"    name {bone}",
            "    direction " + " ".join(f"{d:g}" for d in direction),
            f"    length {blen:g}",
            "    axis " + " ".join(f"{a:g}" for a in ax) + "  XYZ",
        ]
        if dof:
            out.append(f"    dof {dof}")
        out.append("  end")
    children: dict[str, list[str]] = {}
    for bone, parent, *_ in bones:
        children.setdefault(parent, []).append(bone)
    out += [":hierarchy", "  begin"]
    out += [f"    {p} {' '.join(c)}" for p, c in children.items()]
    out += ["  end", ""]
    return "\n".join(out)


@cache
def standard_skeleton() -> AsfSkeleton:
    """The CMU 31-bone layout as an :class:`~fmdistance.io.asf.AsfSkeleton`."""
    return parse_asf(asf_text(), path="<standard CMU skeleton>")
