"""The ``fmdistance`` command line. Each command calls the Python API and prints;
no math lives here. Exit codes: 0 done, 1 bad input (a file, a value), 2 bad usage."""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from . import __version__
from .errors import FMDistanceError
from .io import read
from .profile import EnergyProfile, profile

EXIT_OK, EXIT_INPUT, EXIT_USAGE = 0, 1, 2


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (v > 0 and np.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def _non_negative_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}")
    return v


def _reader_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fps", type=_positive_float, help="frame rate (AMC files carry none: 120 is assumed)")
    p.add_argument("--asf", type=Path, help="skeleton of an AMC (default: SS.asf beside SS_TT.amc)")
    p.add_argument("--skip-frames", type=_non_negative_int, default=0, help="frames to drop from the start")


def profile_table(p: EnergyProfile, variant: str = "euler") -> list[dict]:
    """Rows (channel, energy, mean) of a profile, for printing or export."""
    e = p.energies(variant)
    return [
        {"channel": c.name, "kind": c.kind, "energy": float(e[i]), "mean": float(p.mean_pose[i])}
        for i, c in enumerate(p.channels)
    ]


def _summary(p: EnergyProfile) -> dict:
    return {
        "path": str(p.path) if p.path else None,
        "format": p.format,
        "frames": p.n_frames,
        "fps": p.fps,
        "fps_source": p.fps_source,
        "duration_s": p.duration,
        "channels": len(p.channels),
        "root_horizontal": p.root_horizontal,
        "root_vertical": p.root_vertical,
        "total_energy_euler": float(np.sum(p.euler)),
        "total_energy_quaternion": float(np.sum(p.quaternion)),
        "warnings": list(p.warnings),
    }


def _print_profile(p: EnergyProfile, variant: str, top: int | None, out) -> None:
    s = _summary(p)
    print(f"{s['path']}: {s['format']}, {s['frames']} frames at {s['fps']:g} fps ({s['fps_source']}), "
          f"{s['duration_s']:.2f} s, {s['channels']} channels", file=out)  # fmt: skip
    for w in s["warnings"]:
        print(f"  note: {w}", file=out)
    print(f"  root energy: horizontal {s['root_horizontal']:.4g}, vertical {s['root_vertical']:.4g}", file=out)
    rows = profile_table(p, variant)
    rows.sort(key=lambda r: -r["energy"])
    if top:
        rows = rows[:top]
    print(f"  {'channel':<22} {'energy (' + variant + ')':>18} {'log(E+1)':>9} {'mean':>10}", file=out)
    for r in rows:
        print(f"  {r['channel']:<22} {r['energy']:>18.6g} {np.log1p(r['energy']):>9.3f} {r['mean']:>10.4g}", file=out)


def cmd_profile(args, out) -> int:
    results = []
    for path in args.files:
        p = profile(path, fps=args.fps, asf=args.asf, skip_frames=args.skip_frames, up_axis=args.up_axis)
        results.append(p)
    if args.output == "json":
        data = [{**_summary(p), "energies": profile_table(p, args.variant)} for p in results]
        json.dump(data if len(data) > 1 else data[0], out, indent=2)
        out.write("\n")
    elif args.output == "csv":
        print("path,channel,kind,energy,mean", file=out)
        for p in results:
            for r in profile_table(p, args.variant):
                print(f"{p.path},{r['channel']},{r['kind']},{r['energy']!r},{r['mean']!r}", file=out)
    else:
        for p in results:
            _print_profile(p, args.variant, args.top, out)
    return EXIT_OK


def cmd_info(args, out) -> int:
    for path in args.files:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            m = read(path, fps=args.fps, asf=args.asf, skip_frames=args.skip_frames)
        sk = m.skeleton
        print(f"{m.path}: {m.format.upper()}, {m.n_frames} frames, {m.n_channels} channels, {len(sk.joints)} joints",
              file=out)  # fmt: skip
        raw = f", file says {m.frame_time_raw} s" if m.frame_time_raw else ""
        print(f"  frame rate: {m.fps:g} fps ({m.fps_source}{raw}), duration {m.duration:.3f} s", file=out)
        print(f"  units: angles {sk.angle_unit}, lengths {sk.length_unit}; skeleton signature {sk.signature}", file=out)
        for w in [*m.warnings, *(str(c.message) for c in caught)]:
            print(f"  note: {w}", file=out)
        print(f"  {'joint':<20} {'parent':<18} {'channels':<28} rotation order", file=out)
        for j in sk.joints:
            parent = sk.joints[j.parent].name if j.parent is not None else "-"
            chans = " ".join(sk.channels[c].name.split(".", 1)[1] for c in j.columns) or "-"
            print(f"  {j.name:<20} {parent:<18} {chans:<28} {j.rotation_order or '-'}", file=out)
    return EXIT_OK


def cmd_demo(args, out) -> int:
    from .datasets import synthetic

    folder = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="fmdistance-demo-"))
    folder.mkdir(parents=True, exist_ok=True)
    print(f"Writing one generated take of each class to {folder} (BVH and ASF/AMC) ...", file=out)
    rows = []
    for i, kind in enumerate(synthetic.CLASSES):
        for fmt in ("bvh", "amc"):
            name = f"{kind}.bvh" if fmt == "bvh" else f"{i + 1:02d}_01.amc"
            path = synthetic.write_demo_take(folder / name, kind, seed=i)
            p = profile(path, fps=120 if fmt == "amc" else None)
            joints = p.joint_energies("quaternion")
            top = sorted(joints, key=joints.get, reverse=True)[:3]
            rows.append((kind, fmt, p.n_frames, float(np.log1p(p.euler).sum()), p.root_horizontal, ", ".join(top)))
    print("\nEnergy profile of each take (FMDistance, section 3 of the paper):", file=out)
    print(f"  {'class':<6} {'format':<6} {'frames':>6} {'sum log(E+1)':>13} {'root horiz.':>12}  busiest joints",
          file=out)  # fmt: skip
    for kind, fmt, n, total, horiz, top in rows:
        print(f"  {kind:<6} {fmt:<6} {n:>6} {total:>13.1f} {horiz:>12.1f}  {top}", file=out)
    print(
        "\nEach take is reduced to one energy per channel (smooth, differentiate, square, average),\n"
        "whatever its length; BVH and AMC of the same take give the same numbers. Try:\n"
        f"  fmdistance profile {folder / 'walk.bvh'} --top 10\n"
        f"  fmdistance info {folder / '01_01.amc'}",
        file=out,
    )
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fmdistance", description="Fast similarity of motion-capture takes (FMDistance)."
    )
    parser.add_argument("--version", action="version", version=f"fmdistance {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("profile", help="print the energy profile of motion files")
    p.add_argument("files", nargs="+", type=Path)
    _reader_args(p)
    p.add_argument("--variant", choices=("euler", "quaternion"), default="euler")
    p.add_argument("--up-axis", choices=("x", "y", "z"), default="y")
    p.add_argument("--top", type=_non_negative_int, help="show only the N most energetic channels")
    p.add_argument("--output", "-O", choices=("table", "csv", "json"), default="table")
    p.set_defaults(func=cmd_profile)

    p = sub.add_parser("info", help="what the reader understood of a file")
    p.add_argument("files", nargs="+", type=Path)
    _reader_args(p)
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("demo", help="generate a few takes, profile them and explain")
    p.add_argument("--out", type=Path, help="folder for the generated files (default: a new temporary folder)")
    p.set_defaults(func=cmd_demo)
    return parser


def main(argv: Sequence[str] | None = None, *, out=None) -> int:
    out = out or sys.stdout
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args, out)
    except FMDistanceError as e:
        print(f"fmdistance: error: {e}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("fmdistance: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
