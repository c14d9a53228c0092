"""A glTF file as a document: the JSON and binary chunks of .gltf and .glb, buffers, data URIs and accessors."""

from __future__ import annotations

import base64
import binascii
import json
import os
import struct
import urllib.parse
from pathlib import Path

import numpy as np

from ..errors import MotionFileError, ParseError, UnsupportedFormatError
from . import _limits, _open
from ._files import read_regular

#: Largest ``data:`` URI decoded (bytes of base64 text).
MAX_DATA_URI_BYTES = 256 << 20
#: Largest .glb, .gltf or external buffer read (bytes).
MAX_FILE_BYTES = 2 << 30


_GLB_MAGIC = b"glTF"
_COMPONENTS = {5120: ("b", 1), 5121: ("B", 1), 5122: ("h", 2), 5123: ("H", 2), 5125: ("I", 4), 5126: ("f", 4)}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_NORM = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}


class _Doc:
    """A parsed glTF: its JSON and its buffers (loaded on first use)."""

    def __init__(self, path: Path, gltf: dict, glb_bin: bytes | None, max_data_uri_bytes: int) -> None:
        self.path, self.json, self._bin = path, gltf, glb_bin
        self.max_data_uri_bytes = max_data_uri_bytes
        self._buffers: dict[int, bytes] = {}

    def fail(self, message: str) -> ParseError:
        return ParseError(message, path=self.path)

    def list(self, key: str) -> list:
        v = self.json.get(key, [])
        if not isinstance(v, list):
            raise self.fail(f"glTF {key!r} must be a list")
        return v

    def item(self, key: str, i) -> dict:
        items = self.list(key)
        if not isinstance(i, int) or isinstance(i, bool) or not 0 <= i < len(items) or not isinstance(items[i], dict):
            raise self.fail(f"glTF refers to {key}[{i!r}], which does not exist (there are {len(items)})")
        return items[i]

    def buffer(self, i: int) -> bytes:
        if isinstance(i, int) and i in self._buffers:
            return self._buffers[i]
        b = self.item("buffers", i)
        uri = b.get("uri")
        if uri is None:
            if self._bin is None or i != 0:
                raise self.fail(f"buffer {i} has no uri and the file has no GLB binary chunk")
            data = self._bin
        elif not isinstance(uri, str):
            raise self.fail(f"buffer {i} has a uri that is not a string")
        elif uri.startswith("data:"):
            data = _data_uri(uri, self, i)
        else:
            data = _external(uri, self, i)
        size = b.get("byteLength")
        if not isinstance(size, int) or size < 0 or size > len(data):
            raise self.fail(f"buffer {i} says {size!r} bytes, it holds {len(data)}: truncated or corrupt")
        self._buffers[i] = data
        return data

    def accessor(self, i: int) -> np.ndarray:
        """An accessor's values as float64 (count, width), bounds checked before any copy."""
        a = self.item("accessors", i)
        ctype, kind, count = a.get("componentType"), a.get("type"), a.get("count")
        if not (isinstance(ctype, int) and ctype in _COMPONENTS and isinstance(kind, str) and kind in _WIDTH):
            raise self.fail(f"accessor {i} has an unknown componentType {ctype!r} or type {kind!r}")
        if not isinstance(count, int) or count < 0:
            raise self.fail(f"accessor {i} has a bad count {count!r}")
        if "sparse" in a:
            raise self.fail(f"accessor {i} is sparse: sparse accessors are not read for animation")
        code, size = _COMPONENTS[ctype]
        width = _WIDTH[kind]
        if "bufferView" not in a:
            return np.zeros((count, width))
        v = self.item("bufferViews", a["bufferView"])
        data = self.buffer(v.get("buffer", -1))
        vo, vl = v.get("byteOffset", 0), v.get("byteLength")
        ao = a.get("byteOffset", 0)
        stride = v.get("byteStride") or size * width
        if not all(isinstance(x, int) and x >= 0 for x in (vo, vl, ao, stride)):
            raise self.fail(f"accessor {i} or its buffer view has a bad offset, length or stride")
        if vo + vl > len(data):
            raise self.fail(f"buffer view {a['bufferView']} runs past the end of its buffer: truncated or corrupt")
        need = ao + (count - 1) * stride + size * width if count else 0
        if need > vl or stride < size * width:
            raise self.fail(
                f"accessor {i} declares {count:,} values that do not fit its buffer view ({vl:,} bytes): "
                "an absurd count or a truncated file"
            )
        _limits.check_array_bytes(f"accessor {i}", (count, width), 8, self.path)
        dt = np.dtype(code).newbyteorder("<")
        raw = np.ndarray((count, width), dtype=dt, buffer=data, offset=vo + ao, strides=(stride, size))
        out = raw.astype(np.float64)
        if a.get("normalized") and ctype in _NORM:
            out = np.maximum(out / _NORM[ctype], -1.0)
        return out


def _data_uri(uri: str, doc: _Doc, i: int) -> bytes:
    head, _, payload = uri.partition(",")
    if len(payload) > doc.max_data_uri_bytes:
        raise doc.fail(
            f"buffer {i} is a data URI of {len(payload):,} bytes: over the cap of {doc.max_data_uri_bytes:,} "
            "(max_data_uri_bytes)"
        )
    if not head.endswith(";base64"):
        return urllib.parse.unquote_to_bytes(payload)
    try:
        return base64.b64decode(payload, validate=True)
    except (binascii.Error, ValueError):
        raise doc.fail(f"buffer {i} is a data URI that is not valid base64") from None


def _external(uri: str, doc: _Doc, i: int) -> bytes:
    rel = urllib.parse.unquote(uri)
    folder = doc.path.parent.resolve()
    parsed = urllib.parse.urlparse(uri)
    if parsed.scheme or os.path.isabs(rel) or rel.startswith(("/", "\\")):
        raise doc.fail(f"buffer {i} refers to {uri!r}: only files in the glTF's folder are read")
    target = (folder / rel).resolve()
    if not target.is_relative_to(folder):
        raise doc.fail(f"buffer {i} refers to {uri!r}, outside the glTF's folder: refused (no path traversal)")
    try:
        return read_regular(target, min(MAX_FILE_BYTES, _limits.max_array_bytes()))
    except MotionFileError as e:
        raise doc.fail(f"buffer {i} ({uri!r}): {e.message if hasattr(e, 'message') else e}") from None


def _load(path: Path, max_data_uri_bytes: int = MAX_DATA_URI_BYTES) -> _Doc:
    if os.path.getsize(path) > MAX_FILE_BYTES:
        raise MotionFileError(f"larger than {MAX_FILE_BYTES >> 20} MB: refused", path=path)
    data = _open.read_bytes(path)  # decompressed (a .glb.gz), held to the shared limit
    if not data.strip():
        raise ParseError("an empty glTF file", path=path)
    glb_bin = None
    if data.startswith(_GLB_MAGIC):
        if len(data) < 20:
            raise ParseError("a truncated GLB file: the header ends early", path=path)
        _, version, length = struct.unpack_from("<4sII", data, 0)
        if version != 2:
            raise UnsupportedFormatError(f"a GLB of version {version}: only glTF 2.0 is read", path=path)
        if length > len(data):
            raise ParseError(f"a truncated GLB file: it says {length:,} bytes, it has {len(data):,}", path=path)
        pos, chunks = 12, []
        while pos + 8 <= length:
            clen, ctype = struct.unpack_from("<II", data, pos)
            if pos + 8 + clen > length:
                raise ParseError(f"a truncated GLB chunk at byte {pos} ({clen:,} bytes declared)", path=path)
            chunks.append((ctype, data[pos + 8 : pos + 8 + clen]))
            pos += 8 + ((clen + 3) & ~3)
        if not chunks or chunks[0][0] != 0x4E4F534A:
            raise ParseError("a GLB whose first chunk is not JSON", path=path)
        text = chunks[0][1]
        glb_bin = next((c for t, c in chunks[1:] if t == 0x004E4942), None)
    else:
        text = data
    try:
        gltf = json.loads(text.decode("utf-8-sig"))
    except (UnicodeDecodeError, ValueError) as e:
        raise ParseError(f"the glTF JSON cannot be read: {e}", path=path) from None
    if not isinstance(gltf, dict) or not isinstance(gltf.get("asset"), dict):
        raise UnsupportedFormatError('not a glTF file (no "asset" object)', path=path)
    version = str(gltf["asset"].get("version", ""))
    if not version.startswith("2."):
        raise UnsupportedFormatError(f"glTF version {version!r}: only glTF 2.0 is read", path=path)
    return _Doc(path, gltf, glb_bin, int(max_data_uri_bytes))
