"""FBX and glTF readers (issue 31): the shared CMU conversions against their BVH, generated files for
what those do not cover (several takes, cm and Z-up, step and cubic samplers, no animation), bad files,
and the format registry."""

from __future__ import annotations

import base64
import gzip
import json
import struct
import zlib
from pathlib import Path

import fmdistance
import numpy as np
import pytest
from conftest import DATA, cmu_files, needs_cmu
from fmdistance.errors import MotionFileError, NonFiniteError, NotMotionError, ParseError, TooLargeError
from fmdistance.io import _formats, array_limit, detect_format
from fmdistance.io.gltf import read_gltf, sample
from fmdistance.kinematics import forward_kinematics

try:
    import ufbx  # noqa: F401

    HAVE_UFBX = True
except ImportError:
    HAVE_UFBX = False
needs_ufbx = pytest.mark.skipif(
    not HAVE_UFBX, reason="reading FBX needs the ufbx package (pip install fmdistance[fbx])"
)

TRIALS = [p.relative_to(DATA / "fbx").with_suffix("").as_posix() for p in cmu_files("fbx/*/*.fbx")]


# ----------------------------------------------------------------------------------------------- helpers


def positions_by_name(m) -> dict[str, np.ndarray]:
    p = forward_kinematics(m)
    return {n: p.positions[:, i] for i, n in enumerate(p.names[: p.n_joints])}


def joint_log_energies(p) -> dict[str, float]:
    """log(E + 1) of each joint's quaternion energy (its rotation channels summed), and of the root's
    horizontal and vertical translation."""
    out: dict[str, float] = {}
    for c, e in zip(p.skeleton.channels, p.quaternion, strict=True):
        if c.kind == "rotation":
            out[c.joint] = out.get(c.joint, 0.0) + float(e)
    out = {k: float(np.log1p(v)) for k, v in out.items()}
    out["root horizontal"] = float(np.log1p(p.root_horizontal))
    out["root vertical"] = float(np.log1p(p.root_vertical))
    return out


def channel_log_energies(p) -> dict[str, float]:
    """log(E + 1) of every channel's Euler and quaternion energy, by channel name."""
    out = {f"{n} euler": float(np.log1p(e)) for n, e in zip(p.channel_names, p.euler, strict=True)}
    out |= {f"{n} quaternion": float(np.log1p(e)) for n, e in zip(p.channel_names, p.quaternion, strict=True)}
    return out


def bvh_middle_angles(m, joint) -> np.ndarray:
    """The middle Euler angle of a joint's rotation channels, as the file has it (empty without)."""
    cols = [c for c in joint.columns if m.skeleton.channels[c].kind == "rotation"]
    return np.asarray(m.channels)[:, cols[1]] if len(cols) == 3 else np.zeros(0)


def rested_at_first_frame(m):
    """``m`` with its first frame as the rest pose: each joint's rotations relative to its world
    rotation at frame 0, the world positions unchanged (what an FBX whose nodes hold that frame as
    their own transforms says of the same motion)."""
    from fmdistance.io._world import motion_from_world
    from fmdistance.kinematics import local_rotations

    sk = m.skeleton
    local = local_rotations(sk, np.asarray(m.channels))
    world = np.empty_like(local)
    for j, joint in enumerate(sk.joints):
        world[:, j] = local[:, j] if joint.parent is None else world[:, joint.parent] @ local[:, j]
    pos = positions_by_name(m)
    pos = np.stack([pos[j.name] for j in sk.joints], axis=1)
    return motion_from_world(
        names=[j.name for j in sk.joints], parents=[j.parent for j in sk.joints], rot=world, pos=pos,
        rest_rot=world[0], rest_pos=pos[0], fps=m.fps, fps_source="file", fps_detail=None, path=m.path, fmt="bvh",
        euler_orders=[j.rotation_order for j in sk.joints], length_unit="metres", metadata={}, warnings=[],
        keep_held=True,
    )  # fmt: skip


@pytest.fixture(scope="module")
def bvh_of():
    cache: dict[str, tuple] = {}

    def get(trial: str):
        if trial not in cache:
            m = fmdistance.read(DATA / "bvh" / f"{trial}.bvh")
            cache[trial] = (m, positions_by_name(m), fmdistance.profile(m))
        return cache[trial]

    return get


SEC = 46186158000  # FBX ticks per second


def ascii_fbx(*, up: str = "Z", unit_cm: float = 1.0, stacks=(("Walk", 1.0, 90.0), ("Run", 0.5, -90.0)),
              time_mode: int = 6, mesh_only: bool = False, bind_knee: float | None = None) -> str:  # fmt: skip
    """An ASCII FBX 7.4: bones Hips (100 up) > Knee (50 down) > Foot (40 down) in the file's unit and axes;
    each stack turns the knee about X from 0 to its angle over its length with linear keys (30 fps).
    ``bind_knee``: a bind pose (Y up only) in which the knee is bent by that many degrees about X."""
    up_axis, front_axis, front_sign = (2, 1, -1) if up == "Z" else (1, 2, 1)

    def along_up(v: float) -> tuple[float, float, float]:
        return (0, 0, v) if up == "Z" else (0, v, 0)

    objs, conns = [], []
    bones = (("Hips", 0, along_up(100)), ("Knee", 2001, along_up(-50)), ("Foot", 2002, along_up(-40)))
    for i, (name, parent, t) in enumerate(bones):
        kind = "Mesh" if mesh_only else "LimbNode"
        if not mesh_only:
            objs.append(
                f'\tNodeAttribute: {1001 + i}, "NodeAttribute::{name}", "LimbNode" {{\n\t\tTypeFlags: "Skeleton"\n\t}}'
            )
            conns.append(f'\tC: "OO",{1001 + i},{2001 + i}')
        objs.append(
            f'\tModel: {2001 + i}, "Model::{name}", "{kind}" {{\n\t\tVersion: 232\n\t\tProperties70:  {{\n'
            f'\t\t\tP: "Lcl Translation", "Lcl Translation", "", "A",{t[0]},{t[1]},{t[2]}\n\t\t}}\n\t}}'
        )
        conns.append(f'\tC: "OO",{2001 + i},{parent}')
    for k, (name, length, angle) in enumerate(() if mesh_only else stacks):
        b = 3001 + 10 * k
        stop = int(round(length * SEC))
        objs += [
            f'\tAnimationStack: {b}, "AnimStack::{name}", "" {{\n\t\tProperties70:  {{\n'
            f'\t\t\tP: "LocalStart", "KTime", "Time", "",0\n'
            f'\t\t\tP: "LocalStop", "KTime", "Time", "",{stop}\n\t\t}}\n\t}}',
            f'\tAnimationLayer: {b + 1}, "AnimLayer::Base{k}", "" {{\n\t}}',
            f'\tAnimationCurveNode: {b + 2}, "AnimCurveNode::R", "" {{\n\t\tProperties70:  {{\n'
            f'\t\t\tP: "d|X", "Number", "", "A",0\n\t\t\tP: "d|Y", "Number", "", "A",0\n'
            f'\t\t\tP: "d|Z", "Number", "", "A",0\n\t\t}}\n\t}}',
            f'\tAnimationCurve: {b + 3}, "AnimCurve::", "" {{\n\t\tDefault: 0\n\t\tKeyVer: 4008\n'
            f"\t\tKeyTime: *2 {{\n\t\t\ta: 0,{stop}\n\t\t}}\n\t\tKeyValueFloat: *2 {{\n\t\t\ta: 0,{angle}\n\t\t}}\n"
            "\t\tKeyAttrFlags: *1 {\n\t\t\ta: 24836\n\t\t}\n"
            "\t\tKeyAttrDataFloat: *4 {\n\t\t\ta: 0,0,255790911,0\n\t\t}\n"
            "\t\tKeyAttrRefCount: *1 {\n\t\t\ta: 2\n\t\t}\n\t}",
        ]
        conns += [f'\tC: "OO",{b + 1},{b}', f'\tC: "OO",{b + 2},{b + 1}', f'\tC: "OP",{b + 2},2002, "Lcl Rotation"',
                  f'\tC: "OP",{b + 3},{b + 2}, "d|X"']  # fmt: skip
    if bind_knee is not None:
        a = np.radians(bind_knee)
        rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
        worlds = ((2001, np.eye(3), (0, 100, 0)), (2002, rx, (0, 50, 0)),
                  (2003, rx, (0, 50, 0) + rx @ np.array([0, -40, 0])))  # fmt: skip
        nodes = []
        for node, r, t in worlds:
            m = np.eye(4)
            m[:3, :3], m[:3, 3] = r, t
            values = ",".join(f"{v:.17g}" for v in m.T.ravel())  # FBX: column-major (the translation last)
            nodes.append(f"\t\tPoseNode:  {{\n\t\t\tNode: {node}\n\t\t\tMatrix: *16 {{\n\t\t\t\ta: {values}\n"
                         "\t\t\t}\n\t\t}")  # fmt: skip
        objs.append('\tPose: 4001, "Pose::BIND_POSES", "BindPose" {\n\t\tType: "BindPose"\n\t\tVersion: 100\n'
                    "\t\tNbPoseNodes: 3\n" + "\n".join(nodes) + "\n\t}")  # fmt: skip
    axes = (("UpAxis", up_axis), ("UpAxisSign", 1), ("FrontAxis", front_axis), ("FrontAxisSign", front_sign),
            ("CoordAxis", 0), ("CoordAxisSign", 1))  # fmt: skip
    settings = "\n".join(f'\t\tP: "{k}", "int", "Integer", "",{v}' for k, v in axes)
    return (
        "; FBX 7.4.0 project file\nFBXHeaderExtension:  {\n\tFBXHeaderVersion: 1003\n\tFBXVersion: 7400\n}\n"
        f"GlobalSettings:  {{\n\tVersion: 1000\n\tProperties70:  {{\n{settings}\n"
        f'\t\tP: "UnitScaleFactor", "double", "Number", "",{unit_cm}\n'
        f'\t\tP: "TimeMode", "enum", "", "",{time_mode}\n\t}}\n}}\n'
        "Objects:  {\n" + "\n".join(objs) + "\n}\nConnections:  {\n" + "\n".join(conns) + "\n}\n"
    )


def ascii_fbx6(stacks=(("Walk", 1.0, 90.0), ("Run", 0.5, -90.0))) -> str:
    """The same leg as :func:`ascii_fbx` (Y up, centimetres) in FBX 6.1: ``Takes`` instead of stacks."""
    models = []
    for name, t in (("Hips", (0, 100, 0)), ("Knee", (0, -50, 0)), ("Foot", (0, -40, 0))):
        models.append(
            f'\tModel: "Model::{name}", "Limb" {{\n\t\tVersion: 232\n\t\tProperties60:  {{\n'
            f'\t\t\tProperty: "Lcl Translation", "Lcl Translation", "A+",{t[0]},{t[1]},{t[2]}\n\t\t}}\n'
            f'\t\tTypeFlags: "Skeleton"\n\t}}'
        )
    takes = []
    for name, length, angle in stacks:
        stop = int(round(length * SEC))
        takes.append(
            f'\tTake: "{name}" {{\n\t\tFileName: "{name}.tak"\n\t\tLocalTime: 0,{stop}\n\t\tReferenceTime: 0,{stop}\n'
            '\t\tModel: "Model::Knee" {\n\t\t\tVersion: 1.1\n\t\t\tChannel: "Transform" {\n\t\t\t\tChannel: "R" {\n'
            '\t\t\t\t\tChannel: "X" {\n\t\t\t\t\t\tDefault: 0\n\t\t\t\t\t\tKeyVer: 4005\n\t\t\t\t\t\tKeyCount: 2\n'
            f"\t\t\t\t\t\tKey: 0,0,L,{stop},{angle},L\n\t\t\t\t\t\tColor: 1,1,1\n\t\t\t\t\t}}\n"
            "\t\t\t\t\tLayerType: 2\n\t\t\t\t}\n\t\t\t}\n\t\t}\n\t}"
        )
    return (
        "; FBX 6.1.0 project file\nFBXHeaderExtension:  {\n\tFBXHeaderVersion: 1003\n\tFBXVersion: 6100\n}\n"
        "Objects:  {\n" + "\n".join(models) + "\n\tGlobalSettings:  {\n\t\tVersion: 1000\n\t\tProperties60:  {\n"
        '\t\t\tProperty: "UpAxis", "int", "",1\n\t\t\tProperty: "UpAxisSign", "int", "",1\n'
        '\t\t\tProperty: "FrontAxis", "int", "",2\n\t\t\tProperty: "FrontAxisSign", "int", "",1\n'
        '\t\t\tProperty: "CoordAxis", "int", "",0\n\t\t\tProperty: "CoordAxisSign", "int", "",1\n'
        '\t\t\tProperty: "UnitScaleFactor", "double", "",1\n\t\t\tProperty: "TimeMode", "enum", "",6\n\t\t}\n\t}\n}\n'
        'Connections:  {\n\tConnect: "OO", "Model::Hips", "Model::Scene"\n'
        '\tConnect: "OO", "Model::Knee", "Model::Hips"\n'
        '\tConnect: "OO", "Model::Foot", "Model::Knee"\n}\n'
        'Takes:  {\n\tCurrent: "Walk"\n' + "\n".join(takes) + "\n}\n"
    )


def binary_fbx(records: list[bytes], version: int = 7400) -> bytes:
    """A binary FBX of the given top-level records (32-bit offsets: version < 7500)."""
    out = bytearray(b"Kaydara FBX Binary  \x00\x1a\x00" + struct.pack("<I", version))
    for r in records:
        out += r
    out += b"\x00" * 13
    return bytes(out)


def fbx_record(name: bytes, props: bytes, nprops: int, start: int) -> bytes:
    end = start + 13 + len(name) + len(props)
    return struct.pack("<IIIB", end, nprops, len(props), len(name)) + name + props


def glb(doc: dict, binary: bytes) -> bytes:
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    binary += b"\x00" * (-len(binary) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


class GltfBuilder:
    """glTF 2.0 documents written in code: float accessors in one buffer."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.doc: dict = {"asset": {"version": "2.0"}, "nodes": [], "accessors": [], "bufferViews": [],
                          "buffers": [], "animations": [], "scenes": [{"nodes": [0]}], "scene": 0}  # fmt: skip

    def accessor(self, values, kind: str) -> int:
        a = np.asarray(values, dtype="<f4")
        off = len(self.data)
        self.data += a.tobytes()
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": off, "byteLength": a.nbytes})
        n = a.shape[0]
        self.doc["accessors"].append({"bufferView": len(self.doc["bufferViews"]) - 1, "componentType": 5126,
                                      "count": n, "type": kind})  # fmt: skip
        return len(self.doc["accessors"]) - 1

    def animation(self, name: str, tracks) -> None:
        """tracks: (node, path, times, values, interpolation)."""
        samplers, channels = [], []
        for node, path, times, values, interp in tracks:
            kind = "VEC4" if path == "rotation" else "VEC3"
            samplers.append({"input": self.accessor(times, "SCALAR"), "output": self.accessor(values, kind),
                             "interpolation": interp})  # fmt: skip
            channels.append({"sampler": len(samplers) - 1, "target": {"node": node, "path": path}})
        self.doc["animations"].append({"name": name, "samplers": samplers, "channels": channels})

    def glb(self) -> bytes:
        self.doc["buffers"] = [{"byteLength": len(self.data)}]
        return glb(self.doc, bytes(self.data))

    def gltf(self, folder: Path, name: str = "take.gltf", *, embed: bool = False, uri: str = "take.bin") -> Path:
        if embed:
            b64 = base64.b64encode(bytes(self.data)).decode()
            self.doc["buffers"] = [{"byteLength": len(self.data), "uri": "data:application/octet-stream;base64," + b64}]
        else:
            (folder / uri).parent.mkdir(parents=True, exist_ok=True)
            (folder / uri).write_bytes(bytes(self.data))
            self.doc["buffers"] = [{"byteLength": len(self.data), "uri": uri}]
        path = folder / name
        path.write_text(json.dumps(self.doc))
        return path


def leg(b: GltfBuilder, *, skin: bool = True) -> None:
    """Hips (1 m up) > Knee (0.5 m down) > Foot (0.4 m down), with a skin of the three."""
    b.doc["nodes"] = [
        {"name": "Hips", "translation": [0, 1, 0], "children": [1]},
        {"name": "Knee", "translation": [0, -0.5, 0], "children": [2]},
        {"name": "Foot", "translation": [0, -0.4, 0]},
    ]
    if skin:
        b.doc["skins"] = [{"joints": [0, 1, 2]}]


def qx(deg: float) -> list[float]:
    h = np.radians(deg) / 2
    return [float(np.sin(h)), 0.0, 0.0, float(np.cos(h))]


def foot_at(deg: float) -> np.ndarray:
    """The foot's world position when the knee turns by ``deg`` about x."""
    a = np.radians(deg)
    return np.array([0.0, 0.5 - 0.4 * np.cos(a), -0.4 * np.sin(a)])


# ----------------------------------------------------------------------------- the shared CMU conversions


@needs_cmu
@pytest.mark.parametrize("kind", ["fbx", "glb"])
@pytest.mark.parametrize("trial", TRIALS)
def test_shared_conversions_give_the_bvh_joint_positions_and_energies(trial, kind, bvh_of):
    if kind == "fbx" and not HAVE_UFBX:
        pytest.skip("reading FBX needs the ufbx package (pip install fmdistance[fbx])")
    path = DATA / ("fbx" if kind == "fbx" else "gltf") / f"{trial}.{kind}"
    m = fmdistance.read(path)
    bvh, bvh_pos, bvh_prof = bvh_of(trial)
    assert m.format == ("fbx" if kind == "fbx" else "gltf") and m.fps == bvh.fps == 120.0
    pos = positions_by_name(m)
    assert set(pos) == set(bvh_pos) and m.n_frames == bvh.n_frames
    assert m.skeleton.channels == bvh.skeleton.channels  # joints depth first, in the BVH's order
    size = np.ptp(np.concatenate(list(bvh_pos.values())), axis=0).max()
    for name, x in pos.items():  # every frame, the bind-pose frame 0 included
        np.testing.assert_allclose(x, bvh_pos[name], rtol=0, atol=1e-4 * size, err_msg=name)
    prof = fmdistance.profile(m)
    assert prof.skipped_frames == bvh_prof.skipped_frames == 1  # the bind-pose frame, found on each take
    mine, ref = joint_log_energies(prof), joint_log_energies(bvh_prof)
    assert set(mine) == set(ref)
    worst = max(abs(mine[k] - ref[k]) for k in ref)
    assert worst < 0.01, worst
    # every channel's Euler and quaternion energy: the GLB's rest is the BVH's zero pose; the FBX's
    # nodes hold the BVH's first frame (Blender writes the current pose, and no bind pose without a
    # mesh), so its channels are the BVH's rotations relative to that frame
    ref_prof = bvh_prof if kind == "glb" else fmdistance.profile(rested_at_first_frame(bvh))
    mine, ref = channel_log_energies(prof), channel_log_energies(ref_prof)
    assert set(mine) == set(ref)
    # a reader of rotations gives the principal Euler solution (middle angle within +-90); where
    # the BVH's own curve goes past it (05_08's Hips, from AMC's continuous root), only the
    # quaternion energies can agree
    past = {j.name for j in bvh.skeleton.joints if np.abs(bvh_middle_angles(bvh, j)).max() > 90.0}
    for k in [k for k in ref if k.endswith("euler") and k.split(".")[0] in past]:
        del ref[k]
    worst = max(ref, key=lambda k: abs(mine[k] - ref[k]))
    assert abs(mine[worst] - ref[worst]) < 0.01, (worst, mine[worst], ref[worst])


@needs_cmu
@needs_ufbx
def test_four_formats_library_each_fbx_and_glb_finds_its_own_bvh(tmp_path):
    from fmdistance.features import MIXED_RIG_FEATURE_SET, FMDistance

    roots = []
    for t in TRIALS:
        roots += [DATA / "bvh" / f"{t}.bvh", DATA / "fbx" / f"{t}.fbx", DATA / "gltf" / f"{t}.glb"]
        if (DATA / "asfamc" / f"{t}.amc").is_file():
            roots.append(DATA / "asfamc" / f"{t}.amc")
    out = tmp_path / "four.fmd"
    fmdistance.index_library(roots, out, fps_table=DATA / "index.csv", labels=None)
    table = fmdistance.open_library(out).table()
    fmt = table.meta["format"].astype(str).to_numpy()
    assert {"bvh", "fbx", "gltf"} <= set(fmt)
    names = table.meta["name"].astype(str).to_numpy()
    bvh = np.flatnonzero(fmt == "bvh")
    # the paper-style cons set and the default of a library of several rigs (est weights: an end
    # joint that glTF and FBX write with no end site, such as CMU's thumbs, must still weigh what
    # its bone does, or the z-normalised thumb columns part each file from its BVH)
    for feature_set in ("31-LOG-cons-qua-norm", MIXED_RIG_FEATURE_SET):
        x = np.asarray(FMDistance(feature_set=feature_set).fit_transform(table), dtype=float)
        for kind in ("fbx", "gltf"):
            hits = [
                names[bvh[np.argmin(np.linalg.norm(x[bvh] - x[i], axis=1))]] == names[i]
                for i in np.flatnonzero(fmt == kind)
            ]
            assert len(hits) == len(TRIALS) and all(hits), (feature_set, kind, sum(hits))


@needs_cmu
@needs_ufbx
def test_info_states_units_axes_and_rate_source(capsys):
    from fmdistance.cli import main

    assert main(["info", str(DATA / "fbx" / "35" / "35_18.fbx")]) == 0
    out = capsys.readouterr().out
    assert "FBX time mode" in out and "centimetres" in out and "converted to right-handed Y up" in out
    assert "hold the pose" in out  # the baked scene range past the take's end, dropped and said
    assert main(["info", str(DATA / "gltf" / "35" / "35_18.glb")]) == 0
    out = capsys.readouterr().out
    assert "glTF key times" in out and "skin joints" in out


# ------------------------------------------------------------------------------------- generated FBX


@needs_ufbx
def test_ascii_fbx_in_centimetres_and_z_up_is_converted_to_metres_y_up(tmp_path):
    path = tmp_path / "leg.fbx"
    path.write_text(ascii_fbx(up="Z", unit_cm=1.0))
    m = fmdistance.read(path)
    assert m.fps == 30 and m.n_frames == 31 and "FBX time mode" in m.fps_detail
    assert "centimetres" in m.metadata["unit"] and "+Z" in m.metadata["axes"]
    pos = positions_by_name(m)
    np.testing.assert_allclose(pos["Hips"], np.tile([0, 1, 0], (31, 1)), atol=1e-9)
    np.testing.assert_allclose(pos["Knee"][0], [0, 0.5, 0], atol=1e-9)
    angles = np.linspace(0, 90, 31)
    np.testing.assert_allclose(pos["Foot"], np.array([foot_at(a) for a in angles]), atol=1e-6)
    y_up = tmp_path / "leg_y.fbx"
    y_up.write_text(ascii_fbx(up="Y", unit_cm=100.0))  # metres, Y up: the same figure
    np.testing.assert_allclose(positions_by_name(fmdistance.read(y_up))["Knee"][0], [0, 50, 0], atol=1e-9)


@needs_ufbx
def test_fbx_rate_from_key_spacing_when_the_time_mode_is_the_default(tmp_path):
    path = tmp_path / "default.fbx"
    path.write_text(ascii_fbx(time_mode=0, stacks=(("A", 0.5, 90.0),)))  # keys 0.5 s apart
    m = fmdistance.read(path)
    assert (m.fps, m.n_frames) == (2.0, 2) and "key spacing" in m.fps_detail
    assert fmdistance.read(path, fps=10).n_frames == 6


@needs_ufbx
def test_every_fbx_stack_is_a_take(tmp_path):
    path = tmp_path / "two.fbx"
    path.write_text(ascii_fbx())
    first = fmdistance.read(path)
    assert first.metadata["takes"] == ["Walk", "Run"] and any(getattr(w, "kind", "") == "takes" for w in first.warnings)
    run = fmdistance.read(f"{path}#Run")
    assert run.n_frames == 16 and run.metadata["take"] == "Run"
    assert detect_format(f"{path}#Run") == "fbx"
    with pytest.raises(MotionFileError, match="no animation stack 'Jump'"):
        fmdistance.read(f"{path}#Jump")
    from fmdistance.library._scan import find_motion_files

    found, _ = find_motion_files([tmp_path])
    assert sorted(f.rel for f in found) == ["two.fbx#Run", "two.fbx#Walk"]
    lib = tmp_path / "lib.fmd"
    fmdistance.index_library([tmp_path], lib)
    entries = fmdistance.open_library(lib).entries
    assert sorted(entries["path"].str.rsplit("#", n=1).str[1]) == ["Run", "Walk"]
    assert (entries["status"] == "ok").all() and set(entries["fps_source"]) == {"file"}
    assert set(entries["name"]) == {"two#Walk", "two#Run"}
    from fmdistance.library._reread import read_entry  # what the web player draws

    frames = {row["path"].rsplit("#", 1)[1]: read_entry(row).n_frames for _, row in entries.iterrows()}
    assert frames == {"Walk": 31, "Run": 16}
    assert fmdistance.profile(f"{path}#Run").n_frames == 16


@needs_ufbx
def test_fbx_rotations_are_relative_to_the_bind_pose_when_the_file_has_one(tmp_path):
    path = tmp_path / "bound.fbx"
    path.write_text(ascii_fbx(up="Y", stacks=(("Bend", 1.0, 90.0),), bind_knee=30.0))
    m = fmdistance.read(path)
    assert m.metadata["rest"] == "the bind pose"
    knee = [c for c, ch in enumerate(m.skeleton.channels) if ch.joint == "Knee" and ch.kind == "rotation"]
    rx = np.asarray(m.channels)[:, knee][:, [ch.axis for ch in (m.skeleton.channels[c] for c in knee)].index("x")]
    np.testing.assert_allclose(rx[[0, -1]], [-30.0, 60.0], atol=1e-6)  # the key angles 0 and 90, less the bind's 30
    foot = positions_by_name(m)["Foot"]  # the world positions are the file's, whatever the rest
    np.testing.assert_allclose(foot[-1], [0.0, 0.5, -0.4], atol=1e-6)
    path.write_text(ascii_fbx(up="Y", stacks=(("Bend", 1.0, 90.0),)))
    free = fmdistance.read(path)
    assert free.metadata["rest"].startswith("the nodes' own transforms")
    np.testing.assert_allclose(positions_by_name(free)["Foot"], positions_by_name(m)["Foot"], atol=1e-9)


@needs_ufbx
def test_fbx_6_1_takes_are_read(tmp_path):
    path = tmp_path / "six.fbx"
    path.write_text(ascii_fbx6())
    m = fmdistance.read(path)
    assert m.metadata["fbx_version"] == "6.1" and m.metadata["takes"] == ["Walk", "Run"] and m.n_frames == 31
    np.testing.assert_allclose(positions_by_name(m)["Foot"][-1], foot_at(90), atol=1e-6)
    run = fmdistance.read(f"{path}#Run")
    np.testing.assert_allclose(positions_by_name(run)["Foot"][-1], foot_at(-90), atol=1e-6)


@needs_ufbx
def test_fbx_without_animation_says_so(tmp_path):
    path = tmp_path / "statue.fbx"
    path.write_text(ascii_fbx(mesh_only=True))
    with pytest.raises(NotMotionError, match="no animation"):
        fmdistance.read(path)


@needs_ufbx
@pytest.mark.parametrize(("key", "error", "match"), [
    ("nan", NonFiniteError, "non-finite"), ("1e400", NonFiniteError, "non-finite"),
])  # fmt: skip
def test_fbx_nan_keys_are_refused(tmp_path, key, error, match):
    path = tmp_path / "nan.fbx"
    path.write_text(ascii_fbx(stacks=(("A", 1.0, key),)))
    with pytest.raises(error, match=match):
        fmdistance.read(path)


KNEE = 'P: "Lcl Translation", "Lcl Translation", "", "A",0,0,-50'
UNIT = '"UnitScaleFactor", "double", "Number", "",'
NAN_JOINT = "'Knee' has a non-finite"


@needs_ufbx
@pytest.mark.parametrize(("old", "new", "error", "match"), [
    (KNEE, KNEE.replace("-50", "nan"), NonFiniteError, NAN_JOINT),
    (KNEE, KNEE + '\n\t\t\tP: "Lcl Rotation", "Lcl Rotation", "", "A",nan,0,0', NonFiniteError, NAN_JOINT),
    (KNEE, KNEE + '\n\t\t\tP: "Lcl Scaling", "Lcl Scaling", "", "A",inf,1,1', NonFiniteError, NAN_JOINT),
    (UNIT + "1.0", UNIT + "-5", ParseError, "unit"),
    (UNIT + "1.0", UNIT + "nan", ParseError, "unit"),
])  # fmt: skip
def test_fbx_nan_transforms_and_units_are_refused_clearly(tmp_path, old, new, error, match):
    text = ascii_fbx(stacks=(("A", 1.0, 9.0),))
    assert old in text
    path = tmp_path / "bad.fbx"
    path.write_text(text.replace(old, new))
    with pytest.raises(error, match=match):
        fmdistance.read(path)


@needs_ufbx
def test_an_absurd_fbx_time_span_is_refused_before_sampling(tmp_path):
    path = tmp_path / "long.fbx"
    path.write_text(ascii_fbx(stacks=(("A", 1e6, 9.0),)))  # 30 million frames at 30 fps
    with pytest.raises(ParseError, match="MAX_JOINT_FRAMES"):
        fmdistance.read(path)


@needs_ufbx
def test_fbx_arrays_that_would_inflate_past_the_limit_are_refused_before_reading(tmp_path):
    small = zlib.compress(b"\x00" * 1000)
    # an array claiming 10^9 doubles (8 GB) in a few bytes of zlib
    props = b"d" + struct.pack("<III", 1_000_000_000, 1, len(small)) + small
    path = tmp_path / "bomb.fbx"
    path.write_bytes(binary_fbx([fbx_record(b"Vertices", props, 1, 27)]))
    with pytest.raises(TooLargeError, match="inflate"):
        fmdistance.read(path)
    from fmdistance.io.fbx import read_fbx

    honest = zlib.compress(np.zeros(1000).tobytes())
    path.write_bytes(
        binary_fbx([fbx_record(b"Vertices", b"d" + struct.pack("<III", 1000, 1, len(honest)) + honest, 1, 27)])
    )
    with pytest.raises(TooLargeError, match="max_array_bytes"):
        read_fbx(path, max_array_bytes=4000)  # 8000 bytes declared: over a settable limit
    with array_limit(4000), pytest.raises(TooLargeError, match="inflate"):
        fmdistance.read(path)  # the readers' shared limit is the FBX reader's
    # two arrays, each under the limit, over it together
    two = [fbx_record(b"Vertices", b"d" + struct.pack("<III", 1000, 1, len(honest)) + honest, 1, 27)]
    two.append(fbx_record(b"Normals", b"d" + struct.pack("<III", 1000, 1, len(honest)) + honest, 1, 27 + len(two[0])))
    path.write_bytes(binary_fbx(two))
    with pytest.raises(TooLargeError, match="inflate"):
        read_fbx(path, max_array_bytes=12000)


@needs_ufbx
def test_a_compressed_fbx_that_inflates_past_the_limit_is_refused(tmp_path):
    path = tmp_path / "bomb.fbx.gz"
    text = ascii_fbx(stacks=(("A", 1.0, 9.0),))
    path.write_bytes(gzip.compress(text.encode() + b";" + b" " * 400_000, 9))  # 400 kB of comment
    assert path.stat().st_size < 4000
    with array_limit(100_000), pytest.raises(TooLargeError, match="bomb.fbx.gz"):
        fmdistance.read(path)
    assert fmdistance.read(path).n_frames == 31  # under the default limit it is an ordinary file


@needs_ufbx
def test_sampled_fbx_transforms_over_the_limit_are_refused_before_sampling(tmp_path):
    from fmdistance.io.fbx import read_fbx

    path = tmp_path / "long.fbx"
    path.write_text(ascii_fbx(stacks=(("A", 100.0, 9.0),)))  # 3001 frames of 3 joints: 864 kB of matrices
    with pytest.raises(TooLargeError, match="3,001 frames of 3 joints"):
        read_fbx(path, max_array_bytes=500_000)
    assert read_fbx(path, max_array_bytes=2_000_000).n_frames == 3001


@needs_cmu
@needs_ufbx
@pytest.mark.parametrize("cut", [20, 30, 500, 0.5, 0.999])
def test_truncated_binary_fbx_files_are_refused_clearly(tmp_path, cut):
    data = (DATA / "fbx" / "35" / "35_18.fbx").read_bytes()
    path = tmp_path / "cut.fbx"
    path.write_bytes(data[: int(len(data) * cut) if isinstance(cut, float) else cut])
    with pytest.raises(MotionFileError, match="truncated|cut.fbx"):
        fmdistance.read(path)


@needs_ufbx
def test_truncated_ascii_fbx_is_refused_clearly(tmp_path):
    whole = ascii_fbx().encode()
    path = tmp_path / "cut.fbx"
    path.write_bytes(whole[: len(whole) // 3])  # cut in the middle of the objects
    with pytest.raises(MotionFileError):
        fmdistance.read(path)


# ------------------------------------------------------------------------------------ generated glTF


def test_gltf_samplers_step_linear_and_cubic():
    t = np.array([0.0, 1.0, 2.0])
    v = np.array([[0.0], [1.0], [0.0]])
    at = np.array([0.0, 0.5, 1.0, 1.5, 3.0])
    np.testing.assert_allclose(sample(t, v, "LINEAR", at, rotation=False).ravel(), [0, 0.5, 1, 0.5, 0])
    np.testing.assert_allclose(sample(t, v, "STEP", at, rotation=False).ravel(), [0, 0, 1, 1, 0])
    # cubic: in-tangent, value, out-tangent per key; zero tangents give smoothstep between keys
    cub = np.array([[0.0], [0.0], [0.0], [0.0], [1.0], [0.0], [0.0], [0.0], [0.0]])
    np.testing.assert_allclose(sample(t, cub, "CUBICSPLINE", np.array([0.5, 1.0]), rotation=False).ravel(), [0.5, 1])
    slope = np.array([[0.0], [0.0], [2.0], [2.0], [1.0], [0.0], [0.0], [0.0], [0.0]])  # out-tangent 2 at t = 0
    assert sample(t, slope, "CUBICSPLINE", np.array([0.25]), rotation=False)[0, 0] > 0.25 * 0.5
    q = sample(t[:2], np.array([qx(0), qx(90)]), "LINEAR", np.array([0.5]), rotation=True)
    np.testing.assert_allclose(q[0], qx(45), atol=1e-12)  # slerp, unit length
    q = sample(t[:2], np.array([[0, 0, 0, 2.0], [0, 0, 0, 2.0]]), "STEP", np.array([0.5]), rotation=True)
    np.testing.assert_allclose(q[0], [0, 0, 0, 1])  # normalised


@pytest.mark.parametrize("interp", ["LINEAR", "STEP", "CUBICSPLINE"])
def test_gltf_animations_are_takes_and_samplers_are_evaluated(tmp_path, interp):
    b = GltfBuilder()
    leg(b)
    times = np.arange(11) / 10.0
    angles = np.linspace(0, 90, 11)
    keys = np.array([qx(a) for a in angles])
    if interp == "CUBICSPLINE":
        keys = np.stack([np.zeros_like(keys), keys, np.zeros_like(keys)], axis=1).reshape(-1, 4)
    b.animation("Bend", [(1, "rotation", times, keys, interp)])
    b.animation("Lift", [(0, "translation", times[:6], [[0, 1 + i / 10, 0] for i in range(6)], "LINEAR")])
    path = tmp_path / "leg.glb"
    path.write_bytes(b.glb())
    m = fmdistance.read(path)
    assert m.format == "gltf" and m.fps == 10 and m.n_frames == 11 and m.metadata["takes"] == ["Bend", "Lift"]
    foot = positions_by_name(m)["Foot"]
    np.testing.assert_allclose(foot, np.array([foot_at(a) for a in angles]), atol=1e-6)
    lift = fmdistance.read(f"{path}#Lift")
    np.testing.assert_allclose(positions_by_name(lift)["Hips"][:, 1], 1 + np.arange(6) / 10, atol=1e-6)
    assert read_gltf(path, animation=1).n_frames == 6
    from fmdistance.library._scan import find_motion_files

    assert sorted(f.rel for f in find_motion_files([tmp_path])[0]) == ["leg.glb#Bend", "leg.glb#Lift"]


def test_gltf_step_keys_hold_between_keys_on_an_uneven_key_grid(tmp_path):
    b = GltfBuilder()
    leg(b)
    # keys at 0, 0.1 and 1.0 s: the rate is the median spacing's (odd spacing sampled on a grid)
    times = np.array([0.0, 0.1, 0.2, 1.0])
    keys = np.array([qx(0), qx(0), qx(90), qx(60)])
    b.animation("Step", [(1, "rotation", times, keys, "STEP")])
    path = b.gltf(tmp_path)
    m = fmdistance.read(path)
    assert m.fps == 10 and m.n_frames == 11
    foot = positions_by_name(m)["Foot"]
    np.testing.assert_allclose(foot[1], foot_at(0), atol=1e-6)
    np.testing.assert_allclose(foot[2:10], np.tile(foot_at(90), (8, 1)), atol=1e-6)  # held until the next key
    np.testing.assert_allclose(foot[10], foot_at(60), atol=1e-6)


def test_gltf_without_skin_uses_the_node_tree_and_a_mesh_only_file_has_no_animation(tmp_path):
    b = GltfBuilder()
    leg(b, skin=False)
    b.animation("Bend", [(1, "rotation", [0.0, 1.0], [qx(0), qx(30)], "LINEAR")])
    path = tmp_path / "noskin.glb"
    path.write_bytes(b.glb())
    m = fmdistance.read(path, fps=4)
    assert m.fps_source == "argument" and m.n_frames == 5 and m.joints[0].name == "Hips"
    assert m.metadata["skeleton"] == "node tree (no skin)"
    still = GltfBuilder()
    leg(still)
    still.doc["meshes"] = [{"primitives": []}]
    still.doc["animations"] = []
    path = tmp_path / "statue.glb"
    path.write_bytes(still.glb())
    with pytest.raises(NotMotionError, match="no animation"):
        fmdistance.read(path)
    from fmdistance.library._scan import find_motion_files

    assert {f.rel for f in find_motion_files([tmp_path])[0]} == {"noskin.glb", "statue.glb"}


def test_gltf_rotations_are_relative_to_the_skins_bind_pose(tmp_path):
    def bind_matrices(deg: float) -> list[list[float]]:
        """The inverse bind matrices (column-major) of the leg with the knee bent ``deg`` about x."""
        a = np.radians(deg)
        rx = np.eye(4)
        rx[1:3, 1:3] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
        move = [np.eye(4) for _ in range(3)]
        for m, y in zip(move, (1.0, -0.5, -0.4), strict=True):
            m[1, 3] = y
        worlds = [move[0], move[0] @ move[1] @ rx]
        worlds.append(worlds[1] @ move[2])
        return [np.linalg.inv(w).T.ravel().tolist() for w in worlds]

    b = GltfBuilder()
    leg(b)
    b.doc["skins"][0]["inverseBindMatrices"] = b.accessor(bind_matrices(30.0), "MAT4")
    b.animation("Bend", [(1, "rotation", [0.0, 1.0], [qx(0), qx(90)], "LINEAR")])
    path = tmp_path / "bound.glb"
    path.write_bytes(b.glb())
    m = fmdistance.read(path)
    assert m.metadata["rest"] == "the skins' bind pose (inverse bind matrices)"
    cols = {ch.axis: c for c, ch in enumerate(m.skeleton.channels) if ch.joint == "Knee" and ch.kind == "rotation"}
    np.testing.assert_allclose(np.asarray(m.channels)[[0, -1], cols["x"]], [-30.0, 60.0], atol=1e-4)
    np.testing.assert_allclose(positions_by_name(m)["Foot"][-1], foot_at(90), atol=1e-6)
    b.doc["skins"][0]["inverseBindMatrices"] = b.accessor(bind_matrices(0.0)[:2], "MAT4")
    path.write_bytes(b.glb())
    with pytest.raises(ParseError, match="2 inverse bind matrices of 16 values for 3 joints"):
        fmdistance.read(path)
    del b.doc["skins"][0]["inverseBindMatrices"]
    path.write_bytes(b.glb())
    m = fmdistance.read(path)
    assert m.metadata["rest"] == "the nodes' own transforms"
    np.testing.assert_allclose(np.asarray(m.channels)[[0, -1], cols["x"]], [0.0, 90.0], atol=1e-4)


def test_gltf_buffers_in_the_folder_are_read_and_outside_it_refused(tmp_path):
    b = GltfBuilder()
    leg(b)
    b.animation("Bend", [(1, "rotation", [0.0, 0.5, 1.0], [qx(0), qx(45), qx(90)], "LINEAR")])
    take = tmp_path / "take"
    take.mkdir()
    assert fmdistance.read(b.gltf(take, uri="bin/take.bin")).n_frames == 3
    assert fmdistance.read(b.gltf(take, "embedded.gltf", embed=True)).n_frames == 3
    for uri in ("../secret.bin", "/etc/passwd", "file:///etc/passwd", "bin/../../secret.bin"):
        (tmp_path / "secret.bin").write_bytes(bytes(b.data))
        doc = dict(b.doc, buffers=[{"byteLength": len(b.data), "uri": uri}])
        path = take / "evil.gltf"
        path.write_text(json.dumps(doc))
        with pytest.raises(ParseError, match="only files in the glTF's folder|outside the glTF's folder"):
            fmdistance.read(path)
    with pytest.raises(ParseError, match="over the cap"):
        read_gltf(take / "embedded.gltf", max_data_uri_bytes=10)


def test_bad_gltf_files_get_clear_errors(tmp_path):
    b = GltfBuilder()
    leg(b)
    b.animation("Bend", [(1, "rotation", [0.0, 1.0], [qx(0), qx(90)], "LINEAR")])
    good = b.glb()
    path = tmp_path / "bad.glb"
    for data, match in (
        (good[:10], "truncated"),
        (good[: len(good) - 7], "truncated"),
        (good[:12] + b"\xff" * 8, "truncated|chunk"),
    ):
        path.write_bytes(data)
        with pytest.raises(MotionFileError, match=match):
            fmdistance.read(path)
    huge = json.loads(json.dumps(b.doc))
    huge["accessors"][0]["count"] = 10**12  # an absurd count: refused before any allocation
    huge["buffers"] = [{"byteLength": len(b.data)}]
    path.write_bytes(glb(huge, bytes(b.data)))
    with pytest.raises(ParseError, match="absurd count|do not fit"):
        fmdistance.read(path)
    for key, value in (("componentType", [5126]), ("type", {"VEC4": 1}), ("bufferView", [0])):
        odd = json.loads(json.dumps(b.doc))
        odd["accessors"][1][key] = value  # a list or an object where a number or a name belongs
        odd["buffers"] = [{"byteLength": len(b.data)}]
        path.write_bytes(glb(odd, bytes(b.data)))
        with pytest.raises(ParseError, match="accessor|bufferViews"):
            fmdistance.read(path)
    odd = json.loads(json.dumps(b.doc))
    odd["bufferViews"][0]["buffer"] = [0]
    odd["buffers"] = [{"byteLength": len(b.data)}]
    path.write_bytes(glb(odd, bytes(b.data)))
    with pytest.raises(ParseError, match="buffers"):
        fmdistance.read(path)
    nan = GltfBuilder()
    leg(nan)
    nan.animation("Bend", [(1, "rotation", [0.0, 1.0], [qx(0), [np.nan, 0, 0, 1]], "LINEAR")])
    path.write_bytes(nan.glb())
    with pytest.raises(NonFiniteError, match="NaN"):
        fmdistance.read(path)
    back = GltfBuilder()
    leg(back)
    back.animation("Bend", [(1, "rotation", [1.0, 0.0], [qx(0), qx(90)], "LINEAR")])
    path.write_bytes(back.glb())
    with pytest.raises(ParseError, match="do not increase"):
        fmdistance.read(path)


def test_gltf_memory_is_held_to_the_shared_limit(tmp_path):
    b = GltfBuilder()
    leg(b)
    t = np.linspace(0.0, 10.0, 1201)  # 120 fps for 10 s
    b.animation("Bend", [(1, "rotation", t, [qx(a) for a in np.linspace(0, 90, len(t))], "LINEAR")])
    path = tmp_path / "bend.glb"
    path.write_bytes(b.glb())
    assert fmdistance.read(path).n_frames == 1201
    with array_limit(30_000), pytest.raises(TooLargeError, match="accessor"):
        fmdistance.read(path)  # its 1201 rotation keys take 38 kB as float64
    with array_limit(100_000), pytest.raises(TooLargeError, match="1,201 frames"):
        fmdistance.read(path)  # the keys fit, the sampled matrices of 3 nodes (115 kB) do not
    bomb = tmp_path / "bomb.glb.gz"
    bomb.write_bytes(gzip.compress(b.glb() + b"\x00" * 400_000, 9))
    with array_limit(100_000), pytest.raises(TooLargeError, match="bomb.glb.gz"):
        fmdistance.read(bomb)


# ----------------------------------------------------------------------------------------- the registry


def test_the_registry_lists_every_reader_and_sniffs_content(tmp_path):
    assert set(_formats.names()) == {"bvh", "amc", "npz", "c3d", "fbx", "gltf"}
    assert _formats.extensions()[".glb"] == "gltf" and _formats.extensions()[".fbx"] == "fbx"
    from fmdistance.library._scan import MOTION_SUFFIXES

    assert MOTION_SUFFIXES == _formats.extensions()
    b = GltfBuilder()
    leg(b)
    b.animation("Bend", [(1, "rotation", [0.0, 1.0], [qx(0), qx(90)], "LINEAR")])
    unnamed = tmp_path / "take.bin3"
    unnamed.write_bytes(b.glb())
    assert detect_format(unnamed) == "gltf"
    (tmp_path / "t.dat").write_text(ascii_fbx())
    assert detect_format(tmp_path / "t.dat") == "fbx"
    assert _formats.sniff(b"HIERARCHY\nROOT").name == "bvh" and _formats.sniff(b":FULLY-SPECIFIED").name == "amc"


def test_cli_help_lists_the_registry_formats(capsys):
    from fmdistance.cli import main

    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert all(ext in out for ext in _formats.extensions())
