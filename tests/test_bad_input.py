"""Broken input: every bad file gives one specific ``fmdistance`` error that names the file and line.

All broken files are made here, in code: valid takes are written with
``fmdistance.datasets.synthetic.write_demo_take`` (.bvh, and .amc with its .asf),
cut to a few frames, then broken one way each. Each case asserts the exact
exception class, that ``str(exc)`` is ``path:line[:column]: message`` naming the
file, and the line (and column where one makes sense), both through
``fmdistance.read`` and through the streaming ``fmdistance.profile(path)``.

The last tests feed a few hundred randomly mutated inputs to the native
parsers and to ``fmdistance.read``/``profile``: only fmdistance errors (or a
clean result) may come out, never a panic, another exception type or a
non-finite number. (The Rust parsers have their own, larger mutation test:
``crates/fmcore/tests/fuzz_mutations.rs``.)
"""

from __future__ import annotations

import faulthandler
import os
import random
import re
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import fmdistance
import numpy as np
import pytest
from fmdistance import _core
from fmdistance import errors as E
from fmdistance.datasets.synthetic import write_demo_take
from fmdistance.errors import show_path
from fmdistance.io.asf import parse_asf

BVH_FRAMES = 40  # frames kept of the generated BVH take (the take itself has ~500)
AMC_FRAMES = 20
REPO = Path(__file__).resolve().parents[1]
CMU = next((p for p in (REPO / "shared/data/cmu", REPO.parent / "shared/data/cmu") if p.is_dir()), None)


@pytest.fixture(autouse=True)
def no_hang() -> Iterator[None]:
    """A hang anywhere in a test here (in Rust, where a Python timeout cannot reach) dumps and ends the run."""
    faulthandler.dump_traceback_later(120, exit=True)
    yield
    faulthandler.cancel_dump_traceback_later()


# ---------------------------------------------------------------------------------------------
# valid files and line helpers

Lines = list[bytes]


def split(data: bytes) -> Lines:
    return data.split(b"\n")


def join(lines: Lines) -> bytes:
    return b"\n".join(lines)


def line_no(data: bytes, start: bytes, nth: int = 1, after: int = 0) -> int:
    """1-based number of the ``nth`` line after line ``after`` that starts (less indent) with ``start``."""
    seen = 0
    for i, line in enumerate(split(data), start=1):
        if i > after and line.lstrip(b" \t").startswith(start):
            seen += 1
            if seen == nth:
                return i
    raise AssertionError(f"no line starting with {start!r}")


def token_col(line: bytes, index: int) -> int:
    """1-based column of the ``index``-th whitespace-separated token of ``line``."""
    return [m.start() + 1 for m in re.finditer(rb"\S+", line)][index]


def replace_token(data: bytes, line: int, index: int, new: bytes) -> tuple[bytes, int]:
    """``data`` with token ``index`` of ``line`` replaced by ``new``, and that token's column."""
    ls = split(data)
    m = list(re.finditer(rb"\S+", ls[line - 1]))[index]
    ls[line - 1] = ls[line - 1][: m.start()] + new + ls[line - 1][m.end() :]
    return join(ls), m.start() + 1


def bvh_cut(data: bytes, frames: int, declared: int | None = None) -> bytes:
    """The first ``frames`` frames of a BVH, with ``Frames:`` set to ``declared`` (default: ``frames``)."""
    ls = split(data)
    first = line_no(data, b"Frame Time:")  # data starts on the next line
    head = [re.sub(rb"^Frames:.*", b"Frames: %d" % (frames if declared is None else declared), x) for x in ls[:first]]
    return join(head + ls[first : first + frames] + [b""])


def bvh_frame_line(data: bytes, k: int) -> int:
    """Line of BVH frame ``k`` (1-based)."""
    return line_no(data, b"Frame Time:") + k


def amc_cut(data: bytes, frames: int) -> bytes:
    """The header and first ``frames`` frames of an AMC."""
    ls = split(data)
    try:
        end = line_no(data, b"%d" % (frames + 1), after=line_no(data, b":DEGREES")) - 1
    except AssertionError:
        return data
    return join(ls[:end] + [b""])


def amc_frame_line(data: bytes, k: int) -> int:
    return next(i for i, x in enumerate(split(data), start=1) if x.strip() == b"%d" % k)


def amc_bone_line(data: bytes, k: int, bone: str) -> int:
    """Line of ``bone`` in AMC frame ``k``."""
    return line_no(data, bone.encode() + b" ", after=amc_frame_line(data, k))


def asf_drop_bone(asf: bytes, bone: str) -> bytes:
    """An ASF without ``bone`` (a leaf): its bonedata block and its place in the hierarchy."""
    text = asf.decode()
    text = re.sub(rf"  begin\n    id \d+\n    name {bone}\n(?:    .*\n)*?  end\n", "", text)
    head, hier = text.split(":hierarchy")
    hier = re.sub(rf" {bone}\b", "", hier)
    return (head + ":hierarchy" + hier).encode()


def asf_add_bone(asf: bytes, bone: str, parent: str, dof: str) -> bytes:
    block = f"  begin\n    id 99\n    name {bone}\n    direction 1 0 0\n    length 1\n    axis 0 0 0 XYZ\n"
    block += f"    dof {dof}\n  end\n"
    text = asf.decode().replace(":hierarchy", block + ":hierarchy")
    text = re.sub(rf"(\n    {parent}\b[^\n]*)", rf"\1 {bone}", text, count=1)
    if f" {bone}" not in text.split(":hierarchy")[1]:
        text = text.replace("  end\n", f"    {parent} {bone}\n  end\n")
    return text.encode()


@dataclass(frozen=True)
class Base:
    bvh: bytes  # BVH_FRAMES frames
    amc: bytes  # AMC_FRAMES frames
    asf: bytes
    bvh_full: bytes
    amc_full: bytes


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Base:
    d = tmp_path_factory.mktemp("valid")
    bvh = write_demo_take(d / "walk.bvh", "walk", seed=0).read_bytes()
    amc = write_demo_take(d / "01_01.amc", "walk", seed=0).read_bytes()
    asf = (d / "01.asf").read_bytes()
    b = Base(bvh_cut(bvh, BVH_FRAMES), amc_cut(amc, AMC_FRAMES), asf, bvh, amc)
    # the cut files are valid
    assert fmdistance.read(write(d / "cut", "bvh", b.bvh)).n_frames == BVH_FRAMES
    assert fmdistance.read(write(d / "cut", "amc", b.amc, asf)).n_frames == AMC_FRAMES
    return b


def write(folder: Path, fmt: str, data: bytes, asf: bytes | None = None, stem: str | None = None) -> Path:
    """Writes a motion file (and for AMC its ``01.asf`` beside it) and returns the motion's path."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{stem or ('walk' if fmt == 'bvh' else '01_01')}.{fmt}"
    path.write_bytes(data)
    if fmt == "amc":
        (folder / "01.asf").write_bytes(asf if asf is not None else b"")
    return path


# ---------------------------------------------------------------------------------------------
# the cases


@dataclass(frozen=True)
class Broken:
    data: bytes  # the motion file
    line: int | None
    column: int | None = None
    asf: bytes | None = None  # AMC cases: the ASF written beside it (default: the valid one)
    in_asf: bool = False  # the error is in (and names) the ASF


@dataclass(frozen=True)
class Case:
    id: str
    fmt: str
    exc: type[E.ParseError]
    make: Callable[[Base], Broken]


def _bvh_truncated_mid_frame(b: Base) -> Broken:
    n = bvh_frame_line(b.bvh, 10)
    ls = split(b.bvh)
    return Broken(join(ls[: n - 1] + [b" ".join(ls[n - 1].split()[:25])]), n)  # ends mid-line, no newline


def _bvh_truncated_mid_number(b: Base) -> Broken:
    n = bvh_frame_line(b.bvh, 10)
    ls = split(b.bvh)
    cut = ls[n - 1].index(b" -") + 2  # just after a minus sign
    return Broken(join(ls[: n - 1] + [ls[n - 1][:cut]]), n, cut)


def _bvh_value(new: bytes, k: int = 7, index: int = 4) -> Callable[[Base], Broken]:
    def make(b: Base) -> Broken:
        n = bvh_frame_line(b.bvh, k)
        data, col = replace_token(b.bvh, n, index, new)
        return Broken(data, n, col)

    return make


def _bvh_header_token(start: bytes, index: int, new: bytes, nth: int = 1, dcol: int = 0) -> Callable[[Base], Broken]:
    def make(b: Base) -> Broken:
        n = line_no(b.bvh, start, nth)
        data, col = replace_token(b.bvh, n, index, new)
        return Broken(data, n, col + dcol)

    return make


def _bvh_too_few_values(b: Base) -> Broken:
    n = bvh_frame_line(b.bvh, 5)
    ls = split(b.bvh)
    ls[n - 1] = ls[n - 1].rsplit(b" ", 1)[0]
    return Broken(join(ls), n)


def _bvh_too_many_values(b: Base) -> Broken:
    n = bvh_frame_line(b.bvh, 5)
    ls = split(b.bvh)
    col = len(ls[n - 1]) + 2
    ls[n - 1] += b" 1.5"
    return Broken(join(ls), n, col)


def _bvh_drop_line(start: bytes, nth: int = 1) -> Callable[[Base], Broken]:
    """Removes a line; the error is at the line that took its place, first token."""

    def make(b: Base) -> Broken:
        n = line_no(b.bvh, start, nth)
        ls = split(b.bvh)
        del ls[n - 1]
        return Broken(join(ls), n, token_col(ls[n - 1], 0))

    return make


def _bvh_missing_close_brace(b: Base) -> Broken:
    n = line_no(b.bvh, b"MOTION")
    ls = split(b.bvh)
    assert ls[n - 2] == b"}"
    del ls[n - 2]
    return Broken(join(ls), n - 1, 1)  # at MOTION: 1 unclosed '{'


def _bvh_extra_close_brace(b: Base) -> Broken:
    n = line_no(b.bvh, b"MOTION")
    ls = split(b.bvh)
    ls.insert(n - 1, b"}")
    return Broken(join(ls), n, 1)


def _bvh_missing_open_brace(b: Base) -> Broken:
    n = line_no(b.bvh, b"JOINT lfemur") + 1
    ls = split(b.bvh)
    assert ls[n - 1].strip() == b"{"
    del ls[n - 1]
    return Broken(join(ls), n, token_col(ls[n - 1], 0))  # 'OFFSET' where '{' was expected


def _bvh_truncated_in_header(b: Base) -> Broken:
    return Broken(join(split(b.bvh)[:40]), 40)  # "file ends in the header"


def _bvh_truncated_after_motion(b: Base) -> Broken:
    n = line_no(b.bvh, b"MOTION")
    return Broken(join(split(b.bvh)[:n] + [b""]), n)


def _bvh_binary_garbage(b: Base) -> Broken:
    return Broken(b"\xff\xfe" + random.Random(7).randbytes(4000), 1, 1)


def _bvh_binary_data(b: Base) -> Broken:
    n = bvh_frame_line(b.bvh, 1)
    png = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00\x01\x00"
    return Broken(join(split(b.bvh)[: n - 1] + [png]), n, 1)


def _bvh_nul_in_header(b: Base) -> Broken:
    return Broken(b.bvh.replace(b"ROOT root", b"ROOT ro\x00ot", 1), 2)


def _bvh_ascii_garbage(b: Base) -> Broken:
    return Broken(b"Lorem ipsum dolor sit amet,\nconsectetur adipiscing elit.\n", 1, 1)


def _bvh_non_utf8_joint(b: Base) -> Broken:
    n = line_no(b.bvh, b"JOINT lfemur")
    data = b.bvh.replace(b"JOINT lfemur", b"JOINT lf\xe9mur", 1)
    return Broken(data, n, split(data)[n - 1].index(b"\xe9") + 1)


def _bvh_duplicate_joint(b: Base) -> Broken:
    n = line_no(b.bvh, b"JOINT rfemur")
    return Broken(b.bvh.replace(b"JOINT rfemur", b"JOINT lfemur", 1), n, token_col(split(b.bvh)[n - 1], 0))


def _bvh_frames(declared: int) -> Callable[[Base], Broken]:
    def make(b: Base) -> Broken:  # the error is at the last line read
        return Broken(bvh_cut(b.bvh, BVH_FRAMES, declared), bvh_frame_line(b.bvh, BVH_FRAMES))

    return make


def _amc_value(new: bytes, k: int = 3, bone: str = "lfemur", index: int = 2) -> Callable[[Base], Broken]:
    def make(b: Base) -> Broken:
        n = amc_bone_line(b.amc, k, bone)
        data, col = replace_token(b.amc, n, index, new)
        return Broken(data, n, col)

    return make


def _amc_edit_line(k: int, bone: str, edit: Callable[[bytes], bytes], col: Callable[[bytes], int | None]):
    def make(b: Base) -> Broken:
        n = amc_bone_line(b.amc, k, bone)
        ls = split(b.amc)
        old = ls[n - 1]
        ls[n - 1] = edit(old)
        return Broken(join(ls), n, col(old))

    return make


def _amc_truncated_mid_frame(b: Base) -> Broken:
    n = amc_bone_line(b.amc, 5, "lfemur")
    ls = split(b.amc)
    return Broken(join(ls[: n - 1] + [b" ".join(ls[n - 1].split()[:2])]), n)


def _amc_truncated_between_bones(b: Base) -> Broken:
    n = amc_bone_line(b.amc, 5, "lfoot")
    return Broken(join(split(b.amc)[:n] + [b""]), amc_frame_line(b.amc, 5))  # frame 5 lacks ltoes...


def _amc_drop_bone_line(b: Base) -> Broken:
    n = amc_bone_line(b.amc, 7, "rtibia")
    ls = split(b.amc)
    del ls[n - 1]
    return Broken(join(ls), amc_frame_line(b.amc, 7))


def _amc_duplicate_bone(b: Base) -> Broken:
    n = amc_bone_line(b.amc, 2, "lfemur")
    ls = split(b.amc)
    ls.insert(n, ls[n - 1])
    return Broken(join(ls), n + 1, 1)


def _amc_frame_number(k: int, new: bytes, col: int = 1) -> Callable[[Base], Broken]:
    def make(b: Base) -> Broken:
        n = amc_frame_line(b.amc, k)
        ls = split(b.amc)
        ls[n - 1] = new
        return Broken(join(ls), n, col)

    return make


def _amc_no_first_frame_number(b: Base) -> Broken:
    n = amc_frame_line(b.amc, 1)
    ls = split(b.amc)
    del ls[n - 1]
    return Broken(join(ls), n, 1)  # "root ..." where a frame number is expected


def _amc_keyword_after_frame(b: Base) -> Broken:
    n = amc_frame_line(b.amc, 2) + 1
    ls = split(b.amc)
    ls.insert(n - 1, b":RADIANS")
    return Broken(join(ls), n, 1)


def _amc_binary_garbage(b: Base) -> Broken:
    return Broken(b"\xff\xfe" + random.Random(8).randbytes(4000), 1, 1)


def _amc_asf_lacks_bone(b: Base) -> Broken:
    return Broken(b.amc, amc_bone_line(b.amc, 1, "lthumb"), 1, asf=asf_drop_bone(b.asf, "lthumb"))


def _amc_asf_extra_bone(b: Base) -> Broken:
    return Broken(b.amc, amc_frame_line(b.amc, 1), asf=asf_add_bone(b.asf, "lextra", "lhand", "rx"))


def _amc_asf_fewer_dofs(b: Base) -> Broken:
    asf = b.asf.replace(b"name lfemur\n", b"name lfemur\n    dof rx ry\n", 1)
    asf = re.sub(rb"(name lfemur\n    dof rx ry\n(?:    .*\n)*?)    dof rx ry rz\n", rb"\1", asf)
    n = amc_bone_line(b.amc, 1, "lfemur")
    return Broken(b.amc, n, token_col(split(b.amc)[n - 1], 3), asf=asf)  # the third value is one too many


def _asf(edit: Callable[[bytes], tuple[bytes, int | None, int | None]]) -> Callable[[Base], Broken]:
    def make(b: Base) -> Broken:
        asf, line, col = edit(b.asf)
        return Broken(b.amc, line, col, asf=asf, in_asf=True)

    return make


def _asf_token(start: bytes, index: int, new: bytes, nth: int = 1, column: bool = True):
    """Replaces a token; ``column``: the error gives its column (numbers do, keywords do not)."""

    def edit(asf: bytes):
        n = line_no(asf, start, nth)
        data, col = replace_token(asf, n, index, new)
        return data, n, col if column else None

    return _asf(edit)


def _asf_non_utf8(asf: bytes):
    n = line_no(asf, b"name lfemur")
    data = asf.replace(b"name lfemur", b"name lf\xe9mur", 1)
    return data, n, split(data)[n - 1].index(b"\xe9") + 1


def _asf_duplicate_bone(asf: bytes):
    n = line_no(asf, b"name ltibia")
    return asf.replace(b"name ltibia", b"name lfemur", 1), line_no(asf, b"begin", after=n - 3), None


def _asf_truncated_in_bone(asf: bytes):
    n = line_no(asf, b"name lfemur")
    return join(split(asf)[: n + 1] + [b""]), n - 2, None  # at the bone's 'begin'


def _asf_truncated_in_hierarchy(asf: bytes):
    n = line_no(asf, b"lfemur ltibia")
    return join(split(asf)[:n]) + b"\n", n, None


def _asf_cycle(asf: bytes):
    data = asf.replace(b"    lhipjoint lfemur\n", b"    lhipjoint\n", 1)
    data = data.replace(b"    lfoot ltoes\n", b"    lfoot ltoes lfemur\n", 1)
    return data, line_no(data, b"lfoot ltoes lfemur"), None


def _asf_hierarchy_unknown(asf: bytes):
    return asf.replace(b"lfemur ltibia", b"lfemur ltibiaX", 1), line_no(asf, b"lfemur ltibia"), None


def _asf_no_root_order(asf: bytes):
    return re.sub(rb"\n  order [^\n]*", b"", asf, count=1), None, None


def _asf_nul(asf: bytes):
    n = line_no(asf, b"name lfemur")
    return asf.replace(b"name lfemur", b"name lfe\x00mur", 1), n, None


def _empty(data: bytes) -> Callable[[Base], Broken]:
    return lambda b: Broken(data, None)


CASES: list[Case] = [
    # --- BVH: empty, truncated, binary
    Case("bvh-empty", "bvh", E.EmptyFileError, _empty(b"")),
    Case("bvh-blank-lines", "bvh", E.EmptyFileError, _empty(b"\n  \n\t\r\n")),
    Case("bvh-truncated-mid-frame", "bvh", E.TokenCountError, _bvh_truncated_mid_frame),
    Case("bvh-truncated-mid-number", "bvh", E.NumberError, _bvh_truncated_mid_number),
    Case("bvh-truncated-in-hierarchy", "bvh", E.FormatSyntaxError, _bvh_truncated_in_header),
    Case("bvh-truncated-after-MOTION", "bvh", E.FormatSyntaxError, _bvh_truncated_after_motion),
    Case("bvh-binary-garbage", "bvh", E.EncodingError, _bvh_binary_garbage),
    Case("bvh-binary-frame-data", "bvh", E.NumberError, _bvh_binary_data),
    Case("bvh-nul-in-header", "bvh", E.EncodingError, _bvh_nul_in_header),
    Case("bvh-text-not-bvh", "bvh", E.FormatSyntaxError, _bvh_ascii_garbage),
    Case("bvh-non-utf8-joint-name", "bvh", E.EncodingError, _bvh_non_utf8_joint),
    # --- BVH: token counts and numbers
    Case("bvh-too-few-values", "bvh", E.TokenCountError, _bvh_too_few_values),
    Case("bvh-too-many-values", "bvh", E.TokenCountError, _bvh_too_many_values),
    Case("bvh-nan", "bvh", E.NonFiniteError, _bvh_value(b"nan")),
    Case("bvh-NaN-upper", "bvh", E.NonFiniteError, _bvh_value(b"NaN", index=0)),
    Case("bvh-inf", "bvh", E.NonFiniteError, _bvh_value(b"inf")),
    Case("bvh-minus-inf", "bvh", E.NonFiniteError, _bvh_value(b"-inf", index=61)),
    Case("bvh-1e999", "bvh", E.NonFiniteError, _bvh_value(b"1e999")),
    Case("bvh-malformed-number", "bvh", E.NumberError, _bvh_value(b"1.2.3")),
    Case("bvh-number-with-comma", "bvh", E.NumberError, _bvh_value(b"1,5")),
    Case("bvh-lone-minus", "bvh", E.NumberError, _bvh_value(b"-")),
    Case("bvh-offset-nan", "bvh", E.NonFiniteError, _bvh_header_token(b"OFFSET", 2, b"nan", nth=3)),
    Case("bvh-offset-malformed", "bvh", E.NumberError, _bvh_header_token(b"OFFSET", 1, b"1.x", nth=3)),
    Case("bvh-frame-time-nan", "bvh", E.NonFiniteError, _bvh_header_token(b"Frame Time:", 2, b"nan")),
    Case("bvh-frame-time-zero", "bvh", E.FormatSyntaxError, _bvh_header_token(b"Frame Time:", 2, b"0")),
    Case("bvh-frame-time-negative", "bvh", E.FormatSyntaxError, _bvh_header_token(b"Frame Time:", 2, b"-0.01")),
    Case("bvh-frame-time-denormal", "bvh", E.FormatSyntaxError, _bvh_header_token(b"Frame Time:", 2, b"1e-320")),
    Case("bvh-frame-time-trailing", "bvh", E.FormatSyntaxError,
         _bvh_header_token(b"Frame Time:", 2, b"0.01 7", dcol=5)),  # fmt: skip
    Case("bvh-frames-not-a-number", "bvh", E.FormatSyntaxError, _bvh_header_token(b"Frames:", 1, b"forty")),
    Case("bvh-frames-negative", "bvh", E.FormatSyntaxError, _bvh_header_token(b"Frames:", 1, b"-40")),
    # --- BVH: structure
    Case("bvh-missing-MOTION", "bvh", E.FormatSyntaxError, _bvh_drop_line(b"MOTION")),
    Case("bvh-missing-HIERARCHY", "bvh", E.FormatSyntaxError, _bvh_drop_line(b"HIERARCHY")),
    Case("bvh-missing-close-brace", "bvh", E.FormatSyntaxError, _bvh_missing_close_brace),
    Case("bvh-extra-close-brace", "bvh", E.FormatSyntaxError, _bvh_extra_close_brace),
    Case("bvh-missing-open-brace", "bvh", E.FormatSyntaxError, _bvh_missing_open_brace),
    Case("bvh-unknown-channel", "bvh", E.FormatSyntaxError, _bvh_header_token(b"CHANNELS 6", 3, b"Wrotation")),
    Case("bvh-channel-count-7", "bvh", E.FormatSyntaxError, _bvh_header_token(b"CHANNELS 6", 1, b"7")),
    Case("bvh-duplicate-joint", "bvh", E.FormatSyntaxError, _bvh_duplicate_joint),
    # --- BVH: declared frame count off by more than one
    Case("bvh-frames-declared-plus-2", "bvh", E.FrameCountError, _bvh_frames(BVH_FRAMES + 2)),
    Case("bvh-frames-declared-minus-2", "bvh", E.FrameCountError, _bvh_frames(BVH_FRAMES - 2)),
    Case("bvh-frames-declared-huge", "bvh", E.FrameCountError, _bvh_frames(2**64 - 1)),
    # --- AMC
    Case("amc-empty", "amc", E.EmptyFileError, _empty(b"")),
    Case("amc-blank-lines", "amc", E.EmptyFileError, _empty(b"\n \r\n\t\n")),
    Case("amc-truncated-mid-line", "amc", E.TokenCountError, _amc_truncated_mid_frame),
    Case("amc-truncated-between-bones", "amc", E.MissingBoneError, _amc_truncated_between_bones),
    Case("amc-bone-line-missing", "amc", E.MissingBoneError, _amc_drop_bone_line),
    Case("amc-binary-garbage", "amc", E.EncodingError, _amc_binary_garbage),
    Case("amc-binary-line", "amc", E.EncodingError,
         _amc_edit_line(3, "lfoot", lambda x: b"\x89PNG\x00\x01", lambda x: 1)),  # fmt: skip
    Case("amc-non-utf8-bone-name", "amc", E.EncodingError, _amc_value(b"lf\xe9mur", k=2, index=0)),
    Case("amc-nul-in-value", "amc", E.NumberError, _amc_value(b"1\x002")),
    Case("amc-too-few-values", "amc", E.TokenCountError,
         _amc_edit_line(3, "lfemur", lambda x: x.rsplit(b" ", 1)[0], lambda x: None)),  # fmt: skip
    Case("amc-too-many-values", "amc", E.TokenCountError,
         _amc_edit_line(3, "lfemur", lambda x: x + b" 0.5", lambda x: len(x) + 2)),  # fmt: skip
    Case("amc-nan", "amc", E.NonFiniteError, _amc_value(b"nan")),
    Case("amc-minus-inf", "amc", E.NonFiniteError, _amc_value(b"-inf", bone="root", index=6)),
    Case("amc-1e999", "amc", E.NonFiniteError, _amc_value(b"1e999", index=1)),
    Case("amc-malformed-number", "amc", E.NumberError, _amc_value(b"1.2.3")),
    Case("amc-unknown-bone", "amc", E.UnknownBoneError, _amc_value(b"lfemurr", k=4, index=0)),
    Case("amc-duplicate-bone", "amc", E.DuplicateBoneError, _amc_duplicate_bone),
    Case("amc-frame-gap", "amc", E.FrameSequenceError, _amc_frame_number(3, b"4")),
    Case("amc-frame-repeat", "amc", E.FrameSequenceError, _amc_frame_number(3, b"2")),
    Case("amc-frame-backwards", "amc", E.FrameSequenceError, _amc_frame_number(3, b"1")),
    Case("amc-frame-number-and-junk", "amc", E.FormatSyntaxError, _amc_frame_number(3, b"3 x", col=3)),
    Case("amc-no-frame-number", "amc", E.FormatSyntaxError, _amc_no_first_frame_number),
    Case("amc-keyword-after-frame", "amc", E.FormatSyntaxError, _amc_keyword_after_frame),
    # --- ASF/AMC pairs that do not match
    Case("amc-bone-not-in-asf", "amc", E.UnknownBoneError, _amc_asf_lacks_bone),
    Case("amc-lacks-asf-bone", "amc", E.MissingBoneError, _amc_asf_extra_bone),
    Case("amc-asf-fewer-dofs", "amc", E.TokenCountError, _amc_asf_fewer_dofs),
    # --- ASF (errors name the .asf)
    Case("asf-empty", "amc", E.EmptyFileError, _asf(lambda a: (b"", None, None))),
    Case("asf-binary-garbage", "amc", E.EncodingError,
         _asf(lambda a: (b"\xff" + random.Random(9).randbytes(999), 1, 1))),  # fmt: skip
    Case("asf-non-utf8-name", "amc", E.EncodingError, _asf(_asf_non_utf8)),
    Case("asf-nul", "amc", E.EncodingError, _asf(_asf_nul)),
    Case("asf-malformed-length", "amc", E.NumberError, _asf_token(b"length", 1, b"7.x6", nth=3)),
    Case("asf-nan-direction", "amc", E.NonFiniteError, _asf_token(b"direction", 2, b"nan", nth=2)),
    Case("asf-inf-units-length", "amc", E.NonFiniteError, _asf_token(b"length", 1, b"inf")),
    Case("asf-unknown-dof", "amc", E.FormatSyntaxError, _asf_token(b"dof rx ry rz", 2, b"rw", column=False)),
    Case("asf-bad-angle-unit", "amc", E.FormatSyntaxError, _asf_token(b"angle", 1, b"grad", column=False)),
    Case("asf-duplicate-bone", "amc", E.FormatSyntaxError, _asf(_asf_duplicate_bone)),
    Case("asf-hierarchy-unknown-bone", "amc", E.FormatSyntaxError, _asf(_asf_hierarchy_unknown)),
    Case("asf-hierarchy-cycle", "amc", E.FormatSyntaxError, _asf(_asf_cycle)),
    Case("asf-no-root-order", "amc", E.FormatSyntaxError, _asf(_asf_no_root_order)),
    Case("asf-truncated-in-bone", "amc", E.FormatSyntaxError, _asf(_asf_truncated_in_bone)),
    Case("asf-truncated-in-hierarchy", "amc", E.FormatSyntaxError, _asf(_asf_truncated_in_hierarchy)),
]


def check_error(exc: BaseException, cls: type, path: Path, line: int | None, column: int | None) -> None:
    __tracebackhide__ = True
    assert type(exc) is cls, f"{type(exc).__name__} instead of {cls.__name__}: {exc}"
    assert isinstance(exc, E.FMDistanceError)
    assert exc.path is not None and os.fspath(exc.path) == os.fspath(path)
    assert path.name in str(exc) or show_path(path.name) in str(exc)
    assert (exc.line, exc.column) == (line, column), str(exc)
    where = show_path(path) + (f":{line}" if line else "") + (f":{column}" if line and column else "")
    assert str(exc).startswith(where + ": "), str(exc)
    assert str(exc).encode("utf-8")  # printable even for undecodable names and bytes


@pytest.mark.parametrize("via", ["read", "profile"])
@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_broken_file(case: Case, via: str, base: Base, tmp_path: Path) -> None:
    broken = case.make(base)
    path = write(tmp_path, case.fmt, broken.data, broken.asf if broken.asf is not None else base.asf)
    where = tmp_path / "01.asf" if broken.in_asf else path
    assert issubclass(case.exc, E.ParseError)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning comes before the error
        with pytest.raises(E.FMDistanceError) as info:
            (fmdistance.read if via == "read" else fmdistance.profile)(path)
    check_error(info.value, case.exc, where, broken.line, broken.column)


# ---------------------------------------------------------------------------------------------
# things that are not errors, and errors that are not parse errors


def test_valid_inputs_still_read(base: Base, tmp_path: Path) -> None:
    """Neighbours of the broken cases that are fine: End Site brace on its line, CRLF, BOM, tiny frame time."""
    text = base.bvh.replace(b"End Site\n\t\t\t\t\t\t{", b"End Site {", 1)
    assert b"End Site {" in text
    assert fmdistance.read(write(tmp_path / "a", "bvh", text)).n_frames == BVH_FRAMES
    crlf = b"\xef\xbb\xbf" + base.bvh.replace(b"\n", b"\r\n")
    assert fmdistance.read(write(tmp_path / "b", "bvh", crlf)).n_frames == BVH_FRAMES
    small = base.bvh.replace(b"Frame Time: 0.008333333333", b"Frame Time: 2e-5")  # 50 kHz: odd, not absurd
    assert fmdistance.read(write(tmp_path / "c", "bvh", small)).fps == pytest.approx(5e4)
    amc = b"\xef\xbb\xbf" + base.amc.replace(b"\n", b"\r\n")
    assert fmdistance.read(write(tmp_path / "d", "amc", amc, base.asf)).n_frames == AMC_FRAMES


@pytest.mark.parametrize("off", [+1, -1])
def test_bvh_frame_count_off_by_one_warns(off: int, base: Base, tmp_path: Path) -> None:
    path = write(tmp_path, "bvh", bvh_cut(base.bvh, BVH_FRAMES, BVH_FRAMES + off))
    with pytest.warns(E.FMDistanceWarning, match=f"declares {BVH_FRAMES + off} frames .* holds {BVH_FRAMES}"):
        m = fmdistance.read(path)
    assert m.n_frames == BVH_FRAMES and np.isfinite(m.channels).all()
    assert any("declares" in w for w in m.warnings)
    # streaming: the profile reads, warns, and keeps the note
    with pytest.warns(E.FMDistanceWarning, match="declares"):
        p = fmdistance.profile(path, time_base="paper")  # 40 frames: shorter than the seconds filter
    assert p.n_frames == BVH_FRAMES and np.isfinite(p.euler).all()
    assert any("declares" in w for w in p.warnings)


@pytest.mark.parametrize("n", range(7))
@pytest.mark.parametrize("fmt", ["bvh", "amc"])
def test_zero_to_five_frames(fmt: str, n: int, base: Base, tmp_path: Path) -> None:
    """0 to 5 frames read (0 frames: an empty motion, for both formats); a profile needs 6."""
    data = bvh_cut(base.bvh, n) if fmt == "bvh" else amc_cut(base.amc, n)
    path = write(tmp_path, fmt, data, base.asf)
    m = fmdistance.read(path)
    assert m.channels.shape == (n, 62) and np.isfinite(m.channels).all()
    if n < 6:
        for source in (path, m):
            with pytest.raises(E.TooFewFramesError) as info:
                fmdistance.profile(source)
            assert type(info.value) is E.TooFewFramesError
            assert str(info.value).startswith(f"{path}: {n} frame(s)")
    else:
        # 6 frames: enough for the paper's 5-frame filter, not for the seconds one (41 at 120 fps)
        assert np.isfinite(fmdistance.profile(path, time_base="paper").euler).all()
        with pytest.raises(E.TooFewFramesError):
            fmdistance.profile(path, skip_frames=1, time_base="paper")
        with pytest.raises(E.TooFewFramesError, match="too short"):
            fmdistance.profile(path)


def test_missing_files(base: Base, tmp_path: Path) -> None:
    calls = [
        (fmdistance.read, tmp_path / "nope.bvh", tmp_path / "nope.bvh"),
        (fmdistance.read, tmp_path / "nope.amc", tmp_path / "nope.amc"),
        (fmdistance.read, tmp_path / "nope", tmp_path / "nope"),
        (fmdistance.profile, tmp_path / "nope.bvh", tmp_path / "nope.bvh"),
        (fmdistance.profile, tmp_path / "nope.amc", tmp_path / "nope.amc"),
    ]
    amc = write(tmp_path / "x", "amc", base.amc, base.asf)
    calls.append((lambda p: fmdistance.read(p, asf=tmp_path / "none.asf"), amc, tmp_path / "none.asf"))
    for fn, path, named in calls:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", E.AssumedValueWarning)
            with pytest.raises(E.MotionFileNotFoundError) as info:
                fn(path)
        assert isinstance(info.value, FileNotFoundError)
        assert str(info.value) == f"{named}: no such file"


def _odd_dir(tmp_path: Path) -> Path:
    d = tmp_path / os.fsdecode(b"caf\xe9 \xff")  # not UTF-8: a str with surrogate escapes
    try:
        d.mkdir()
    except (OSError, UnicodeEncodeError):
        pytest.skip("the file system does not take non-UTF-8 names")
    return d


@pytest.mark.parametrize("fmt", ["bvh", "amc"])
def test_non_utf8_file_name_reads(fmt: str, base: Base, tmp_path: Path) -> None:
    d = _odd_dir(tmp_path)
    path = write(d, fmt, base.bvh if fmt == "bvh" else base.amc, base.asf, stem="walk\udcff" if fmt == "bvh" else None)
    n = BVH_FRAMES if fmt == "bvh" else AMC_FRAMES
    for p in (path, os.fspath(path), os.fsencode(path)):
        m = fmdistance.read(p)
        assert m.n_frames == n and m.path == path
    for p in (path, os.fspath(path)):
        assert fmdistance.profile(p, time_base="paper").n_frames == n  # shorter than the seconds filter
    # a broken file there: the message shows the name, escaped, and can be printed
    bad = base.bvh.replace(b"Frames: 40", b"Frames: x") if fmt == "bvh" else base.amc.replace(b"\n2\n", b"\n5\n")
    path.write_bytes(bad)
    for p in (path, os.fsencode(path)):
        with pytest.raises(E.ParseError) as info:
            fmdistance.read(p)
        assert show_path(path) in str(info.value) and "\\udcff" in str(info.value)
        str(info.value).encode("utf-8")


def test_profile_bytes_path(base: Base, tmp_path: Path) -> None:
    path = write(_odd_dir(tmp_path), "bvh", base.bvh)
    assert fmdistance.profile(os.fsencode(path), time_base="paper").n_frames == BVH_FRAMES


@pytest.mark.parametrize("value", [b"1e300", b"1.7e308", b"-2e15"])
def test_huge_values_are_refused_with_their_line(value: bytes, base: Base, tmp_path: Path) -> None:
    """Finite values too large for energies (they used to end in "energies overflow" without a line)
    are refused by the parser, naming line and column, when read and when profiled."""
    line = bvh_frame_line(base.bvh, 3)
    data, column = replace_token(base.bvh, line, 0, value)
    path = write(tmp_path, "bvh", data)
    for read in (fmdistance.read, fmdistance.profile):
        with pytest.raises(E.NumberError, match="out of range") as info:
            read(path)
        assert (info.value.line, info.value.column) == (line, column)
    ok, _ = replace_token(base.bvh, line, 0, b"1e15")  # the bound itself is a number like any other
    assert np.isfinite(fmdistance.profile(write(tmp_path / "ok", "bvh", ok), time_base="paper").euler).all()


# ---------------------------------------------------------------------------------------------
# random mutations

TOKENS = [b"nan", b"inf", b"-inf", b"1e999", b"1e-320", b"-", b".", b"{", b"}", b"\n", b"\r", b"\x00", b"\xff",
          b"\xe9", b"MOTION", b"End Site", b"JOINT x", b"ROOT r", b"Frames: 3", b"Frame Time: 0", b"CHANNELS 7",
          b"99999999999999999999", b"-0", b"1", b"2", b"root", b":DEGREES", b"#", b"   "]  # fmt: skip


def mutate(rng: random.Random, data: bytes) -> bytes:
    d = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        op = rng.randrange(7)
        i = rng.randrange(len(d) + 1)
        if op == 0 and d:
            d[min(i, len(d) - 1)] ^= 1 << rng.randrange(8)
        elif op == 1:
            d[i:i] = bytes([rng.randrange(256)])
        elif op == 2:
            del d[i : i + rng.randint(1, 64)]
        elif op == 3:
            j = rng.randrange(len(d) + 1)
            d[i:i] = d[j : j + rng.randint(1, 256)]
        elif op == 4:
            d[i : i + rng.randint(0, 4)] = rng.choice(TOKENS)
        elif op == 5:  # a whole line removed or repeated
            s = d.rfind(b"\n", 0, i) + 1
            e = d.find(b"\n", i)
            e = len(d) if e < 0 else e + 1
            d[s:e] = d[s:e] * rng.choice([0, 2])
        else:
            del d[i:]
    return bytes(d)


def seeds(base: Base) -> list[tuple[str, bytes, list[tuple[str, int]] | None]]:
    layout = list(parse_asf(base.asf).layout)
    out = [("bvh", bvh_cut(base.bvh, 8), None), ("amc", amc_cut(base.amc, 3), layout)]
    if CMU is not None:  # real files, if present, cut to their first ~20 KB at a line end
        for f in sorted(CMU.glob("bvh/*/*.bvh"))[:2]:
            raw = f.read_bytes()[:20_000]
            out.append(("bvh", raw[: raw.rfind(b"\n") + 1], None))
        for f in sorted(CMU.glob("asfamc/*/*.amc"))[:2]:
            asf = f.parent / f"{f.stem.split('_')[0]}.asf"
            if asf.is_file():
                raw = f.read_bytes()[:20_000]
                out.append(("amc", raw[: raw.rfind(b"\n") + 1], list(parse_asf(asf.read_bytes()).layout)))
    return out


def test_mutated_inputs_core(base: Base) -> None:
    """A few hundred mutated inputs straight into the native parsers: CoreParseError or a clean result only."""
    rng = random.Random(20240611)
    pool = seeds(base)
    kinds: dict[str, int] = {}
    for n in range(600):  # bench/bench_robustness.py times inputs like these
        fmt, seed, layout = pool[n % len(pool)]
        data = mutate(rng, seed)
        try:
            if fmt == "bvh":
                header, frames, info = _core.read_bvh_bytes(data)
                assert frames.shape == (info["frames"], header["n_channels"])
            else:
                info, frames = _core.read_amc_bytes(data, layout)
                assert frames.shape == (info["frames"], sum(k for _, k in layout))
            assert np.isfinite(frames).all(), "a non-finite value got through"
            kinds["ok"] = kinds.get("ok", 0) + 1
        except _core.CoreParseError as e:
            kind, message, line, column = e.args
            assert kind in E.KIND_TO_ERROR and isinstance(message, str) and message
            assert isinstance(line, int) and isinstance(column, int) and column >= 0
            assert line >= 1 or kind == "empty", f"{kind} error without a line: {message}"
            assert line <= len(re.split(rb"\r\n|\r|\n", data)), (line, message)  # LF, CRLF and CR end lines
            kinds[kind] = kinds.get(kind, 0) + 1
        except BaseException as e:  # a PanicException is a BaseException
            pytest.fail(f"{type(e).__name__} from a mutated {fmt} ({data[:80]!r}...): {e}")
    assert len(kinds) >= 5, kinds  # the mutations reach many different errors


def test_mutated_files_python(base: Base, tmp_path: Path) -> None:
    """Mutated files (BVH, AMC and ASF) through read and profile: only fmdistance errors, with the file named."""
    rng = random.Random(7)
    for n in range(150):
        fmt = ("bvh", "amc", "asf")[n % 3]
        if fmt == "bvh":
            data, asf = mutate(rng, bvh_cut(base.bvh, 8)), None
        elif fmt == "amc":
            data, asf = mutate(rng, amc_cut(base.amc, 8)), base.asf
        else:
            data, asf = amc_cut(base.amc, 8), mutate(rng, base.asf)
        path = write(tmp_path / str(n), "bvh" if fmt == "bvh" else "amc", data, asf)
        fn = fmdistance.read if n % 2 else fmdistance.profile
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", E.FMDistanceWarning)
                out = fn(path)
            values = out.channels if n % 2 else out.mean_pose
            assert np.isfinite(values).all()
        except E.FMDistanceError as e:
            assert isinstance(e, E.ParseError | E.TooFewFramesError), repr(e)
            assert e.path is not None and Path(e.path).name in str(e)
            if isinstance(e, E.ParseError) and not isinstance(e, E.EmptyFileError):
                # only an ASF that lacks a whole section (":root", ":bonedata") has no line to point at
                assert e.line or os.fspath(e.path).endswith(".asf"), f"no line: {e}"
        except BaseException as e:
            pytest.fail(f"{type(e).__name__} from {fn.__name__} of a mutated {fmt}: {e}\n{data[:200]!r}")
