"""The registry of motion-file formats: the one list the scanner, ``read``, ``profile``, ``info``,
the web app and the CLI help read. A new format is a reader module and one entry here.

Each :class:`Format` says its extensions, how its content is told from its first bytes, what
its reader takes from the file, and what it can do: whether ``profile`` streams it from the
path (BVH, AMC, npz: no Motion kept) or reads it whole first, whether a file holds several
takes (``file.fbx#take``), and which optional extra it needs.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

from .fbx import is_fbx
from .gltf import is_gltf

__all__ = ["Format", "FORMATS", "by_name", "by_extension", "sniff", "extensions", "names", "help_text"]


def _bvh(head: bytes, text: bytes) -> bool:
    return text[:9].upper() == b"HIERARCHY"


def _npz(head: bytes, text: bytes) -> bool:
    return head[:4] in (b"PK\x03\x04", b"PK\x05\x06")  # a zip: NumPy's savez


def _c3d(head: bytes, text: bytes) -> bool:
    return len(head) >= 512 and head[1:2] == b"\x50"  # the C3D header's key byte


def _amc(head: bytes, text: bytes) -> bool:
    return text[:1] in (b"#", b":") or text[:1].isdigit()


def _fbx(head: bytes, text: bytes) -> bool:
    return is_fbx(head)


def _gltf(head: bytes, text: bytes) -> bool:
    return is_gltf(head)


@dataclass(frozen=True)
class Format:
    """One format fmdistance reads."""

    #: Short name (``Motion.format``, the ``format=`` argument, the library's ``format`` column).
    name: str
    #: File extensions, lower case with the dot; the first is the usual one.
    extensions: tuple[str, ...]
    #: A line for help texts.
    title: str
    #: What the reader takes from the file (the README's formats table).
    reads: str
    #: ``module:function`` of the reader, called as ``fn(path, fps, skip_frames=..., **options)``.
    reader: str
    #: Tells the format from the first (decompressed) bytes: ``(head, head without leading blanks)``.
    sniffer: Callable[[bytes, bytes], bool]
    #: ``profile`` streams it from the path (no Motion kept); else it reads the Motion first.
    streams: bool = False
    #: A file may hold several takes, addressed as ``file.ext#take``.
    takes: bool = False
    #: The file carries its own frame rate (``index`` keeps it unless told otherwise).
    own_rate: bool = True
    #: The file says its vertical axis (else ``up_axis`` applies).
    own_up: bool = False
    #: The optional extra its reader needs (``pip install fmdistance[extra]``), if any.
    extra: str | None = None
    #: The reader takes a skeleton file beside the motion (``asf=`` for AMC).
    skeleton_file: bool = False

    def read(self, path, fps=None, **options):
        """Reads ``path`` with this format's reader."""
        module, _, fn = self.reader.partition(":")
        return getattr(importlib.import_module(module, __package__), fn)(path, fps, **options)


FORMATS: tuple[Format, ...] = (
    Format(
        "bvh", (".bvh",), "BVH (Biovision hierarchy)",
        "joint tree and offsets, channels in file order, Frame Time", ".bvh:read_bvh", _bvh, streams=True,
    ),
    Format(
        "amc", (".amc",), "ASF/AMC (Acclaim, CMU)",
        "the ASF's bones, axes and DOF; the AMC's frames (120 fps assumed)", ".amc:read_amc", _amc,
        streams=True, own_rate=False, skeleton_file=True,
    ),
    Format(
        "npz", (".npz",), "AMASS / SMPL .npz",
        "poses (axis-angle), trans, mocap_framerate, gender, betas", ".npz:read_npz", _npz, streams=True, own_up=True,
    ),
    Format(
        "c3d", (".c3d",), "C3D markers", "marker trajectories, POINT:RATE, units, gaps", ".c3d:read_c3d", _c3d,
        own_up=True, extra="c3d",
    ),
    Format(
        "fbx", (".fbx",), "FBX (binary or ASCII, 6.1-7.7)",
        "bones of the node hierarchy evaluated by ufbx (pre/post rotations, pivots, inherit modes), every "
        "animation stack, time mode (or key spacing), unit and axes converted to metres Y-up",
        ".fbx:read_fbx", _fbx, takes=True, own_up=True, extra="fbx",
    ),
    Format(
        "gltf", (".glb", ".gltf"), "glTF 2.0 (.glb, .gltf + buffers)",
        "skin joints (or the node tree), every animation, STEP/LINEAR/CUBICSPLINE samplers, rate from key times",
        ".gltf:read_gltf", _gltf, takes=True, own_up=True,
    ),
)  # fmt: skip

_BY_NAME = {f.name: f for f in FORMATS}
_BY_EXT = {e: f for f in FORMATS for e in f.extensions}
#: The order contents are sniffed in (AMC, the loosest test, last).
_SNIFF_ORDER = ("bvh", "npz", "fbx", "gltf", "c3d", "amc")


def names() -> tuple[str, ...]:
    """The formats' names, in registry order."""
    return tuple(f.name for f in FORMATS)


def extensions() -> dict[str, str]:
    """Extension (``".bvh"``) to format name, for every format."""
    return {e: f.name for e, f in _BY_EXT.items()}


def by_name(name: str) -> Format | None:
    """The format named ``name`` (case-insensitive), else None."""
    return _BY_NAME.get(str(name).lower())


def by_extension(ext: str) -> Format | None:
    """The format of an extension (``".fbx"`` or ``"fbx"``), else None."""
    ext = ext.lower()
    return _BY_EXT.get(ext if ext.startswith(".") else "." + ext)


def sniff(head: bytes) -> Format | None:
    """The format a file's first (decompressed) bytes say, else None."""
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    for name in _SNIFF_ORDER:
        f = _BY_NAME[name]
        if f.sniffer(head, text):
            return f
    return None


def help_text() -> str:
    """One line per format, for the CLI help: ``.bvh  BVH (...)``."""
    return "; ".join(f"{'/'.join(f.extensions)} {f.title}" for f in FORMATS)
