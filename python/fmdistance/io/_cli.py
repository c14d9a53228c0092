"""``fmdistance profile`` and ``fmdistance info``: what the readers make of motion files (registered by
:mod:`fmdistance.cli`). Nothing here computes."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

from .._argtypes import EXIT_OK, add_format_arg, add_rig_args
from .._argtypes import non_negative_int as _non_negative_int
from .._argtypes import reader_args as _reader_args
from .._argtypes import time_base_arg as _time_base_arg
from ..checks import KINDS as _FLAG_KINDS
from ..checks import kind_of as _kind_of
from ..errors import TooFewFramesError
from ..profile import EnergyProfile, profile
from ..rig import rest_pose, root_chain
from . import read

__all__ = ["add_parsers", "cmd_info", "cmd_profile", "profile_table"]


def _label(note: str) -> str:
    """``warning`` for what the checks flag (energies likely wrong), ``note`` for the rest."""
    return "warning" if _kind_of(note) in _FLAG_KINDS else "note"


def profile_table(p: EnergyProfile, variant: str = "euler", top: int | None = None) -> list[dict]:
    """Rows (channel, kind, energy, mean) of a profile for printing or export: in channel order, or the
    ``top`` most energetic, highest first."""
    e = p.energies(variant)
    rows = [
        {"channel": c.name, "kind": c.kind, "energy": float(e[i]), "mean": float(p.mean_pose[i])}
        for i, c in enumerate(p.channels)
    ]
    if top:
        rows = sorted(rows, key=lambda r: -r["energy"])[:top]
    return rows


def _summary(p: EnergyProfile) -> dict:
    return {
        "path": str(p.path) if p.path else None,
        "format": p.format,
        "frames": p.n_frames,
        "fps": p.fps,
        "fps_source": p.fps_source,
        "fps_detail": p.fps_detail,
        "compression": p.compression,
        "up_axis": p.up_axis,
        "duration_s": p.duration,
        "channels": len(p.channels),
        "root_horizontal": p.root_horizontal,
        "root_vertical": p.root_vertical,
        "body_root": p.body_root,
        "root_chain": list(p.root_chain),
        "skipped_frames": p.skipped_frames,
        "bind_pose_frames": p.bind_pose.frames if p.bind_pose is not None else 0,
        "total_energy_euler": p.total_energy("euler"),
        "total_energy_quaternion": p.total_energy("quaternion"),
        "warnings": list(p.warnings),
        "warning_kinds": [_kind_of(w) for w in p.warnings],
    }


def _print_profile(p: EnergyProfile, variant: str, top: int | None, out) -> None:
    s = _summary(p)
    packed = f" ({s['compression']}-compressed)" if s["compression"] else ""
    src = s["fps_source"] + (f", {s['fps_detail']}" if s["fps_detail"] else "")
    # the file's frames and duration, as `info` and the web app give them; the profiled part apart
    n = s["frames"] + s["skipped_frames"]
    part = f" ({s['frames']} profiled)" if s["skipped_frames"] else ""
    print(f"{s['path']}: {s['format']}{packed}, {n} frames{part} at {s['fps']:g} fps ({src}), "
          f"{max(n - 1, 0) / s['fps']:.2f} s, {s['channels']} channels, up axis {s['up_axis']}", file=out)  # fmt: skip
    for w in p.warnings:
        print(f"  {_label(w)}: {w}", file=out)
    print(f"  root energy: horizontal {s['root_horizontal']:.4g}, vertical {s['root_vertical']:.4g} "
          f"(world position of {p.body_root})", file=out)  # fmt: skip
    if p.skipped_frames:
        why = "a bind pose found on the take" if p.bind_pose is not None and p.bind_pose.frames else "--skip-frames"
        print(f"  skipped frames: {p.skipped_frames} ({why})", file=out)
    rows = profile_table(p, variant, top or len(p.channels))
    print(f"  {'channel':<22} {'energy (' + variant + ')':>18} {'log(E+1)':>9} {'mean':>10}", file=out)
    for r in rows:
        print(f"  {r['channel']:<22} {r['energy']:>18.6g} {np.log1p(r['energy']):>9.3f} {r['mean']:>10.4g}", file=out)


def cmd_profile(args, out) -> int:
    results = []
    for path in args.files:
        p = profile(path, fps=args.fps, asf=args.asf, skip_frames=args.skip_frames, up_axis=args.up_axis,
                    keep_leading_frames=args.keep_leading_frames, time_base=args.time_base)  # fmt: skip
        results.append(p)
    if args.format == "json":  # always a list, one object per file
        data = [{**_summary(p), "energies": profile_table(p, args.variant, args.top)} for p in results]
        json.dump(data, out, indent=2)
        out.write("\n")
    elif args.format == "csv":
        print("path,channel,kind,energy,mean", file=out)
        for p in results:
            for r in profile_table(p, args.variant, args.top):
                print(f"{p.path},{r['channel']},{r['kind']},{r['energy']!r},{r['mean']!r}", file=out)
    else:
        for p in results:
            _print_profile(p, args.variant, args.top, out)
    return EXIT_OK


def cmd_info(args, out) -> int:
    for path in args.files:
        if Path(path).suffix == ".fmd":  # a library: its entries and how many copies it holds
            from ..library import Library  # lazy: loads pyarrow

            lib = Library.open(path)
            print(f"{path}: fmdistance library, {len(lib)} entries ({len(lib.ok)} read)", file=out)
            from ..library._cli import print_copies  # lazy: loads pyarrow

            print_copies(path, out)
            continue
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            m = read(path, fps=args.fps, asf=args.asf, skip_frames=args.skip_frames or 0)
            p = _info_profile(m, args)
        sk = m.skeleton
        kind = f" ({m.metadata['model']})" if "model" in m.metadata else ""
        packed = f", read through {m.compression} (compressed file)" if m.compression else ""
        print(f"{m.path}: {m.format.upper()}{kind}, {m.n_frames} frames, {m.n_channels} channels, "
              f"{len(sk.joints)} joints{packed}", file=out)  # fmt: skip
        raw = f", file says {m.frame_time_raw} s" if m.frame_time_raw else ""
        raw += f", from {m.fps_detail}" if m.fps_detail else ""
        print(f"  frame rate: {m.fps:g} fps ({m.fps_source}{raw}), duration {m.duration:.3f} s "
              "((frames - 1) / fps)", file=out)  # fmt: skip
        print(f"  up axis: {_up_text(m)}", file=out)
        print(f"  units: angles {sk.angle_unit}, lengths {sk.length_unit}; skeleton signature {sk.signature}", file=out)
        meta = _metadata_text(m.metadata)
        if meta:
            print(f"  file metadata: {meta}", file=out)
        if m.quaternions is not None and m.format in ("fbx", "gltf"):
            print("  rotations: evaluated world transforms of the node tree, relative to the rest pose: quaternion "
                  "energies from them, Euler channels derived in each joint's order", file=out)  # fmt: skip
        elif m.quaternions is not None:
            print("  rotations: stored per joint (axis-angle): quaternion energies from them, Euler channels "
                  f"derived in {sk.joints[0].rotation_order} order", file=out)  # fmt: skip
        for w in [*m.warnings, *(str(c.message) for c in caught)]:
            print(f"  {_label(w)}: {w}", file=out)
        _print_root(p, out)
        print(f"  {'joint':<20} {'parent':<18} {'channels':<28} rotation order", file=out)
        for j in sk.joints:
            parent = sk.joints[j.parent].name if j.parent is not None else "-"
            chans = " ".join(sk.channels[c].name.split(".", 1)[1] for c in j.columns) or "-"
            print(f"  {j.name:<20} {parent:<18} {chans:<28} {j.rotation_order or '-'}", file=out)
        _print_rig(sk, args.body_map, out)
    return EXIT_OK


def _up_text(m) -> str:
    if m.up_axis is None:
        return "y (the file does not say; --up-axis sets another)"
    why = {"npz": "AMASS world frame, z-up", "c3d": m.metadata.get("up_from", "assumed")}.get(m.format, "the file's")
    why = m.metadata["axes"] if m.format in ("fbx", "gltf") and "axes" in m.metadata else why
    return f"{m.up_axis} ({why})"


def _metadata_text(meta: dict) -> str:
    parts = []
    for key in ("gender", "subject", "unit", "surface_model_type", "take", "fbx_version", "fbx_encoding", "creator",
                "generator", "skeleton", "rest"):  # fmt: skip
        if meta.get(key) not in (None, ""):
            parts.append(f"{key} {meta[key]}")
    if "betas" in meta:
        b = meta["betas"]
        parts.append(f"{len(b)} betas [" + ", ".join(f"{v:.3g}" for v in b[:4]) + (", ...]" if len(b) > 4 else "]"))
    if len(meta.get("takes") or ()) > 1:
        parts.append(f"{len(meta['takes'])} takes ({', '.join(map(repr, meta['takes']))}: read one as FILE#TAKE)")
    if "missing_fraction" in meta:
        parts.append(f"{100 * meta['missing_fraction']:.1f}% of marker samples missing")
    if meta.get("analog_channels"):
        parts.append(f"{meta['analog_channels']} analog channels (not read)")
    return ", ".join(parts)


def _info_profile(m, args) -> EnergyProfile | None:
    """The take's profile for ``info`` (bind pose, body root), or None where it has too few frames."""
    try:
        return profile(
            m, keep_leading_frames=args.keep_leading_frames or args.skip_frames is not None, time_base=args.time_base
        )
    except TooFewFramesError:
        return None


def _print_root(p: EnergyProfile | None, out) -> None:
    """Which joint carries the body, why, and the leading frames left out."""
    if p is None:
        return

    print(f"  body root: {root_chain(p.skeleton).describe()}", file=out)
    print(f"  time base: {p.describe_time_base()}", file=out)
    print(f"  lengths: {p.describe_lengths()}", file=out)
    if p.heading_source:
        print(f"  heading: the lateral axis {p.heading_source}", file=out)
    b = p.bind_pose
    if b is not None and b.frames:
        print(f"  bind pose: {b.message()}", file=out)
    elif b is not None:
        print("  bind pose: none found at the start", file=out)


def _print_rig(skeleton, body_map, out) -> None:
    """The rig layer's joint map of a skeleton, joint by joint, and whether it is humanoid."""
    from ..features import body_map as _body_map  # lazy: loads pandas, pyarrow
    from ..features import joint_weights  # lazy: loads pandas, pyarrow

    bm = _body_map(skeleton, body_map)
    rig = bm.rig
    print(f"  rig: {rig.summary()}", file=out)
    if rig.topology:
        print(f"  tree: {rig.topology}", file=out)
    rp = rest_pose(skeleton, rig)
    for joint, canonical, length in rp.repaired:
        print(f"  note: {joint} ({canonical}) has a bone of length 0: est weights give it {length:.4g} "
              f"(the standard body's proportion to the bone next to it)", file=out)  # fmt: skip
    weights = joint_weights(skeleton, body_map=body_map)
    moving = {c.joint for c in skeleton.channels if c.kind == "rotation"}
    print(f"  {'joint':<24} {'canonical':<10} {'side':<6} {'body part':<12} {'est m_j':>8}  how", file=out)
    for m in rig.joints:
        p = bm.placements.get(m.joint)
        part = f"{p.upper_lower} {p.limb_trunk}" if p is not None else "-"
        w = f"{weights[m.joint]:.4g}" if m.joint in moving else "-"
        if m.placed:
            how = {"cmu": "CMU name", "name": "name", "root": "top node", "topology": "tree",
                   "override": "mapping file"}[m.source]  # fmt: skip
            how = f"{how}: {m.note}" if m.note and m.source in ("name", "topology") else how
        elif m.source == "override":
            how = "left out by the mapping file"
        else:
            how = f"not mapped: {m.note}" if m.note else "not mapped"
        side = m.side or ("-" if p is None else p.side)
        print(f"  {m.joint:<24} {m.canonical or '-':<10} {side:<6} {part:<12} {w:>8}  {how}", file=out)


def add_parsers(sub) -> None:
    """Adds ``profile`` and ``info`` to an argparse sub-parser set."""
    p = sub.add_parser("profile", help="print the energy profile of motion files")
    p.add_argument("files", nargs="+", type=Path, help=".bvh or .amc files")
    _reader_args(p)
    _time_base_arg(p)
    p.add_argument("--variant", choices=("euler", "quaternion"), default="euler", help="which energies to show")
    p.add_argument("--up-axis", choices=("x", "y", "z"),
                   help="the vertical axis of the root (default: the file's own, as AMASS z; else y)")  # fmt: skip
    p.add_argument("--top", type=_non_negative_int, help="only the N most energetic channels (every output format)")
    add_format_arg(p)
    p.set_defaults(func=cmd_profile)

    p = sub.add_parser("info", help="what the reader understood of a file, and how its joints map to a body")
    p.add_argument("files", nargs="+", type=Path, help=".bvh or .amc files")
    _reader_args(p)
    _time_base_arg(p)
    add_rig_args(p, unmapped=False)
    p.set_defaults(func=cmd_info)
