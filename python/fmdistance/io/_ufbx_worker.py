"""The FBX reader's worker process: ufbx evaluates one file here, away from the caller.

The Python ufbx binding (0.0.5) can crash the interpreter when the garbage collector frees its
wrapper objects, so it runs in a child process (:func:`fmdistance.io.fbx.read_fbx` starts it):
the collector is off, the file's bytes come on stdin after a JSON line of options, and the
evaluated world matrices go back on stdout as a JSON line and raw float64 arrays; the process then ends
at once (``os._exit``), with no teardown (each frame's evaluated scene is freed as soon as its
matrices are copied: that is safe, and it keeps the memory of a long take bounded). A crash here
is an error for that one file, and the memory the child may take is capped (``RLIMIT_AS``).

This file imports nothing of fmdistance, nor NumPy (ufbx and the standard library only).
"""

from __future__ import annotations

import array
import gc
import itertools
import json
import math
import os
import statistics
import sys

#: Every object of the binding stays referenced until the process ends: none is ever freed.
_KEEP: list = []


def _flat(m) -> tuple[float, ...]:
    """A ufbx Matrix (a tuple of four Vec3 columns c0 c1 c2 c3) as 12 floats, column by column."""
    return (*m[0], *m[1], *m[2], *m[3])


def _rate(scene, ufbx) -> tuple[float, str]:
    settings = scene.settings
    mode = settings.time_mode
    _KEEP.extend((settings, mode))
    if int(mode) != int(ufbx.TimeMode.DEFAULT):
        fps = float(settings.frames_per_second)
        label = mode.name.lstrip("E").lower().replace("_", " ") if hasattr(mode, "name") else str(mode)
        return fps, f"FBX time mode ({label}: {fps:.6g} fps)"
    times: set[float] = set()
    curves = list(scene.anim_curves)
    keys = [list(c.keyframes) for c in curves]
    _KEEP.extend((curves, keys))
    for ks in keys:
        for k in ks:
            times.add(round(float(k.time), 9))
    ordered = sorted(times)
    steps = [b - a for a, b in itertools.pairwise(ordered) if b > a]
    if steps:
        return 1.0 / float(statistics.median(steps)), "FBX key spacing (the time mode is the default)"
    return float(settings.frames_per_second), "FBX default time mode (no keys to measure)"


def work(opts: dict, data: bytes) -> tuple[dict, dict]:
    import ufbx  # lazy: optional (fmdistance[fbx])

    try:
        scene = ufbx.load_memory(
            data, ignore_geometry=True, ignore_embedded=True, load_external_files=False, node_depth_limit=1000
        )
    except ufbx.TruncatedFileError:
        return {"error": "parse", "message": "a truncated FBX file"}, {}
    except ufbx.UnsupportedVersionError as e:
        return {"error": "unsupported", "message": f"an FBX version ufbx does not read ({e})"}, {}
    except ufbx.UnrecognizedFileFormatError:
        return {"error": "unsupported", "message": "not an FBX file ufbx recognises"}, {}
    except (ufbx.OutOfMemoryError, ufbx.MemoryLimitError, ufbx.AllocationLimitError):
        return {"error": "memory", "message": "reading it needs more memory than the reader allows"}, {}
    except ufbx.UfbxError as e:
        return {"error": "parse", "message": f"cannot be read as FBX: {type(e).__name__}: {e}"}, {}
    _KEEP.append(scene)
    stacks = list(scene.anim_stacks)
    _KEEP.append(stacks)
    takes = [{"name": str(s.name), "start": float(s.time_begin), "stop": float(s.time_end)} for s in stacks]
    if opts.get("mode") == "takes":
        return {"takes": takes}, {}
    all_nodes = list(scene.nodes)
    curves = list(scene.anim_curves)
    mesh_list = list(scene.meshes)
    n_curves, meshes = len(curves), len(mesh_list)
    nodes = [n for n in all_nodes if not n.is_root]
    _KEEP.extend((all_nodes, curves, mesh_list, nodes))
    if not stacks or n_curves == 0:
        return {"error": "not_motion", "message": f"no animation: the file holds {len(nodes)} nodes, {meshes} "
                "meshes and no animation stack that moves them"}, {}  # fmt: skip
    names = [t["name"] for t in takes]
    stack = opts.get("stack")
    if stack is None:
        chosen = 0
    elif isinstance(stack, int) or (stack not in names and str(stack).isdigit()):
        chosen = int(stack)
        if not 0 <= chosen < len(stacks):
            return {"error": "no_stack", "message": f"no animation stack {chosen} (the file has {len(stacks)})"}, {}
    elif stack in names:
        chosen = names.index(stack)
    else:
        listed = ", ".join(map(repr, names))
        return {"error": "no_stack", "message": f"no animation stack {stack!r} (the file has {listed})"}, {}
    st = stacks[chosen]
    anim = st.anim
    _KEEP.extend((st, anim))
    begin, end = takes[chosen]["start"], takes[chosen]["stop"]
    if not (math.isfinite(begin) and math.isfinite(end)) or end < begin:
        return {"error": "parse", "message": f"animation stack {names[chosen]!r} has a bad time span"}, {}
    if opts.get("fps") is not None:
        raw, detail = float(opts["fps"]), None
    else:
        raw, detail = _rate(scene, ufbx)
    if not (math.isfinite(raw) and opts["min_fps"] <= raw <= opts["max_fps"]):
        why = f"the file's frame rate {raw!r} fps cannot be right: give the rate (--fps)"
        return {"error": "parse", "message": why}, {}
    step = 1.0 / raw  # on the keys themselves: a custom 120.0005 fps is keyed at 120.0005
    bone = int(ufbx.ElementType.BONE)
    picked = [n for n in nodes if int(n.attrib_type) == bone]
    if not picked:
        skip = {int(ufbx.ElementType.MESH), int(ufbx.ElementType.CAMERA), int(ufbx.ElementType.LIGHT)}
        picked = [n for n in nodes if int(n.attrib_type) not in skip]
    if not picked:
        return {"error": "not_motion", "message": "no animation: the file holds no node to animate"}, {}
    n_frames = int(math.floor((end - begin) / step + 1e-6)) + 1
    if n_frames * len(picked) > opts["max_joint_frames"]:
        return {"error": "parse", "message": f"stack {names[chosen]!r} spans {n_frames:,} frames of {len(picked)} "
                f"joints: over fbx.MAX_JOINT_FRAMES ({opts['max_joint_frames']:,})"}, {}  # fmt: skip
    ids = [int(n.element_id) for n in all_nodes]
    index = {e: i for i, e in enumerate(ids)}
    ups = [n.parent for n in all_nodes]
    _KEEP.extend((picked, ups))
    parent_of = [None if up is None else index.get(int(up.element_id)) for up in ups]
    # depth first down the hierarchy, siblings in the file's order (a BVH's joint order; ufbx lists
    # the nodes by depth)
    kids: dict[int | None, list[int]] = {}
    for i, up in enumerate(parent_of):
        kids.setdefault(up, []).append(i)
    chosen_nodes = {index[int(n.element_id)] for n in picked}
    pick, todo = [], list(reversed(kids.get(None, [])))
    while todo:
        i = todo.pop()
        if i in chosen_nodes:
            pick.append(i)
        todo.extend(reversed(kids.get(i, [])))
    picked = [all_nodes[i] for i in pick]
    slot = {i: k for k, i in enumerate(pick)}
    parents = []
    for i in pick:
        up = parent_of[i]
        while up is not None and up not in slot:
            up = parent_of[up]
        parents.append(-1 if up is None else slot[up])
    bind = {}
    poses = list(scene.poses)
    bone_poses = [list(p.bone_poses) if p.is_bind_pose else [] for p in poses]
    bone_nodes = [[bp.bone_node for bp in bps] for bps in bone_poses]
    _KEEP.extend((poses, bone_poses, bone_nodes))
    for bps, bns in zip(bone_poses, bone_nodes, strict=True):
        for bp, bn in zip(bps, bns, strict=True):
            if bn is not None:
                bind.setdefault(int(bn.element_id), bp.bone_to_world)
    rest = array.array("d", [x for i in pick for x in _flat(bind.get(ids[i], all_nodes[i].node_to_world))])
    need = n_frames * len(pick) * 12 * 8  # the world matrices, float64
    if need > opts["max_array_bytes"]:
        return {"error": "too_large", "message": f"stack {names[chosen]!r} spans {n_frames:,} frames of {len(picked)} "
                f"joints: their transforms would take {need:,} bytes, over the limit of {opts['max_array_bytes']:,} "
                "one array may take"}, {}  # fmt: skip
    width = 12 * len(pick)
    world = array.array("d", [0.0]) * (n_frames * width)
    for f in range(n_frames):
        ev = scene.evaluate(anim, begin + f * step)
        evn = list(ev.nodes)
        # flattened in Python, one conversion a frame (np.asarray of each nested tuple took two
        # thirds of the reading time; NumPy is not imported here at all: its import was a fifth)
        mats = [evn[i].node_to_world for i in pick]
        world[f * width : (f + 1) * width] = array.array("d", [x for m in mats for x in _flat(m)])
        # each evaluated scene is freed at once (its nodes first): kept, they would take ~8 kB a node a frame
        del mats, evn, ev
    settings = scene.settings
    ax = settings.axes
    md = scene.metadata
    _KEEP.extend((settings, ax, md))
    head = {
        "takes": takes,
        "chosen": chosen,
        "raw_fps": raw,
        "fps_detail": detail,
        "names": [str(n.name) for n in picked],
        "parents": parents,
        "orders": [int(n.rotation_order) for n in picked],
        "axes": [int(ax.right), int(ax.up), int(ax.front)],
        "unit_meters": float(settings.unit_meters),
        "version": int(md.version),
        "ascii": bool(md.ascii),
        "creator": str(md.creator),
        "bind_pose": bool(bind),
        "arrays": [["rest", [len(pick), 4, 3]], ["world", [n_frames, len(pick), 4, 3]]],
    }
    return head, {"rest": rest, "world": world}


def main() -> None:
    gc.disable()
    opts = json.loads(sys.stdin.buffer.readline())
    limit = int(opts.get("max_memory") or 0)
    if limit:
        try:
            import resource  # lazy: POSIX only

            _soft, hard = resource.getrlimit(resource.RLIMIT_AS)  # a caller's own cap (web uploads) stays
            cap = limit if hard == resource.RLIM_INFINITY else min(limit, hard)
            resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
        except (ImportError, ValueError, OSError):
            pass
    data = sys.stdin.buffer.read()
    try:
        head, arrays = work(opts, data)
    except MemoryError:
        head, arrays = {"error": "memory", "message": "reading it needs more memory than the reader allows"}, {}
    except Exception as e:  # noqa: BLE001 - any failure is this file's error, said to the parent
        head, arrays = {"error": "parse", "message": f"ufbx failed: {type(e).__name__}: {e}"}, {}
    out = sys.stdout.buffer
    out.write(json.dumps(head).encode() + b"\n")
    for name, _shape in head.get("arrays", []):  # float64 in this machine's byte order, one after another
        out.write(memoryview(arrays[name]))
    out.flush()
    os._exit(0)


if __name__ == "__main__":
    main()
