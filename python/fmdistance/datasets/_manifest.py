"""What a download leaves beside the files: its report, the manifest, the checksums, the label and rate tables."""

from __future__ import annotations

import csv
import errno
import hashlib
import re
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import FMDistanceError, show_path
from ..io.writers import atomic_write
from ._catalog import (
    _TRIAL_RE,
    _index_map,
    _paper_map,
    _sort_key,
    paper226_labels,
)
from ._http import (
    _DiskFull,
    _is_plain_file,
)

MANIFEST_NAME = "MANIFEST.csv"
CHECKSUMS_NAME = "checksums.sha256"
FRAME_RATES_NAME = "frame_rates.csv"
LABELS_NAME = "labels.csv"
MANIFEST_COLUMNS = ("path", "bytes", "sha256", "url")


# --------------------------------------------------------------------------- the report


@dataclass
class DownloadReport:
    """What a :func:`download_cmu` run did. Every file planned is in exactly one of
    ``downloaded``, ``skipped`` or ``failed`` (paths relative to ``dest``)."""

    dest: Path
    mirror: str
    trials: list[str] = field(default_factory=list)
    #: Files fetched (whole or the rest of a ``.part``) in this run.
    downloaded: list[str] = field(default_factory=list)
    #: Files already complete, with the size and SHA-256 the manifest records.
    skipped: list[str] = field(default_factory=list)
    #: (path, reason) of files not complete after this run.
    failed: list[tuple[str, str]] = field(default_factory=list)
    #: Bytes received in this run.
    bytes: int = 0
    #: Downloaded files continued from a ``.part`` with a ``Range`` request.
    resumed: list[str] = field(default_factory=list)
    #: Local files that did not match the manifest (corrupted), fetched again.
    redownloaded: list[str] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """Whether every file is complete."""
        return not self.failed

    @property
    def files(self) -> int:
        return len(self.downloaded) + len(self.skipped) + len(self.failed)

    def summary(self) -> str:
        mb = self.bytes / 1e6
        text = (
            f"{len(self.trials)} trials, {self.files} files into {show_path(self.dest)}: "
            f"{len(self.downloaded)} downloaded ({mb:.1f} MB"
            + (f", {len(self.resumed)} resumed" if self.resumed else "")
            + (f", {len(self.redownloaded)} corrupted copies replaced" if self.redownloaded else "")
            + f"), {len(self.skipped)} already complete, {len(self.failed)} failed in {self.seconds:.1f} s"
        )
        for path, reason in self.failed[:20]:
            text += f"\n  failed {path}: {reason}"
        if len(self.failed) > 20:
            text += f"\n  ... and {len(self.failed) - 20} more failures"
        return text


# --------------------------------------------------------------------------- manifest and tables


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(1 << 20):
            h.update(chunk)
    return h.hexdigest()


def _atomic_text(path: Path):
    """An atomic UTF-8 text write of a file in the destination (the one implementation, fsynced)."""
    return atomic_write(path, "w", newline="")


def _read_manifest(dest: Path) -> dict[str, dict[str, str]]:
    """path -> row of ``MANIFEST.csv``; rows that cannot be understood are dropped (those files are fetched again)."""
    p = dest / MANIFEST_NAME
    if not _is_plain_file(p):  # missing, or a link, FIFO...: not read (and replaced when written)
        return {}
    try:
        with open(p, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError, csv.Error):
        return {}
    out: dict[str, dict[str, str]] = {}
    for r in rows:
        path, size, sha = (r.get("path") or "").strip(), (r.get("bytes") or "").strip(), (r.get("sha256") or "")
        if path and size.isdigit() and re.fullmatch(r"[0-9a-f]{64}", sha.strip()):
            out[path] = {"path": path, "bytes": size, "sha256": sha.strip(), "url": (r.get("url") or "").strip()}
    return out


def _write_manifest(dest: Path, manifest: dict[str, dict[str, str]]) -> None:
    rows = sorted(manifest.values(), key=lambda r: r["path"])
    with _atomic_text(dest / MANIFEST_NAME) as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(MANIFEST_COLUMNS)
        for r in rows:
            w.writerow([r[c] for c in MANIFEST_COLUMNS])
    with _atomic_text(dest / CHECKSUMS_NAME) as f:
        for r in rows:
            f.write(f"{r['sha256']}  {r['path']}\n")


def _save_manifest(dest: Path, manifest: dict[str, dict[str, str]]) -> None:
    """:func:`_write_manifest`, a full disk raising :class:`_DiskFull` (the run stops cleanly)."""
    try:
        _write_manifest(dest, manifest)
    except OSError as e:
        if e.errno in (errno.ENOSPC, errno.EDQUOT):
            raise _DiskFull(e.strerror or str(e)) from None
        raise FMDistanceError(f"cannot write {show_path(dest / MANIFEST_NAME)}: {e.strerror or e}") from None


def _write_tables(dest: Path, manifest: dict[str, dict[str, str]]) -> None:
    """``frame_rates.csv`` and ``labels.csv`` for the complete AMC files in the manifest."""
    trials = sorted(
        {Path(p).stem for p in manifest if p.lower().endswith(".amc") and _TRIAL_RE.match(Path(p).stem)},
        key=_sort_key,
    )
    index, paper, labels = _index_map(), _paper_map(), paper226_labels()
    with _atomic_text(dest / FRAME_RATES_NAME) as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["trial", "fps"])
        for t in trials:
            if t in index and index[t].get("fps"):
                w.writerow([t, f"{float(index[t]['fps']):g}"])
    with _atomic_text(dest / LABELS_NAME) as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["trial", "label", "category_code"])
        for t in trials:
            if t in labels:
                w.writerow([t, labels[t], paper[t]["category_code"]])
