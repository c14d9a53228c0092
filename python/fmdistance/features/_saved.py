"""A fitted metric saved to a file (``fmdistance fit-metric``), and read back for ``search --metric FILE``.

The file (``.fmm``, JSON) holds everything the search needs, with no pickle: the feature set, its
columns and layout (the rig), the normalisation fitted on the library, the LDA projection, and a
fingerprint of the library it was fitted on. Used with a library whose feature layout differs (another
rig, another feature set's columns) it is refused with a message saying what differs; used with another
library of the same layout it works, with a note (the normalisation is the fitted library's).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._version import __version__
from ..errors import FMDistanceError
from ..table import ProfileTable
from ._compute import Layout, _check_unmapped, _compute, as_table, select_entries
from ._metric import LinearMetric
from ._names import parse_feature_set

__all__ = ["SavedMetric", "fit_metric", "library_fingerprint", "METRIC_FORMAT"]

METRIC_FORMAT = "fmdistance-metric"
_VERSION = 1


def library_fingerprint(table: ProfileTable) -> str:
    """A hash of which takes a table holds (their content hashes, else their names and paths)."""
    meta = table.meta
    shas = meta["sha256"].tolist() if "sha256" in meta else [None] * len(meta)
    paths = meta["path"].tolist() if "path" in meta else [""] * len(meta)
    keys = [
        str(sha) if isinstance(sha, str) and sha else f"{name}|{path}"
        for sha, name, path in zip(shas, meta["name"].tolist(), paths, strict=True)
    ]
    return hashlib.sha256("\n".join(sorted(keys)).encode()).hexdigest()[:16]


def layout_fingerprint(feature_set: str, columns, signature: str | None) -> str:
    text = json.dumps([feature_set, [str(c) for c in columns], signature])
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass
class SavedMetric:
    """A fitted :class:`~fmdistance.features.FMDistance` with ``metric="lda"``, and where it came from.

    Attributes
    ----------
    transformer : FMDistance
        Fitted: normalisation, layout and projection.
    library : str
        The library file it was fitted on (as given).
    fingerprint : str
        :func:`library_fingerprint` of the entries it was fitted on.
    n_entries : int
    """

    transformer: object
    library: str
    fingerprint: str
    n_entries: int

    @property
    def feature_set(self) -> str:
        return self.transformer.spec_.name  # type: ignore[attr-defined]

    @property
    def layout_fingerprint(self) -> str:
        t = self.transformer
        return layout_fingerprint(self.feature_set, t.columns_, t.skeleton_signature_)  # type: ignore[attr-defined]

    # ------------------------------------------------------------------ checks
    def check(self, table: ProfileTable, where: str = "the metric") -> list[str]:
        """Raises when ``table``'s features are laid out otherwise than the fitted library's; notes else."""
        t = self.transformer
        spec = t.spec_  # type: ignore[attr-defined]
        try:
            _x, cols, *_ = _compute(
                as_table(table), spec, t._overrides(), _check_unmapped(t.unmapped), t.layout_  # type: ignore[attr-defined]
            )
        except FMDistanceError as e:
            raise FMDistanceError(
                f"{where} ({self.feature_set}, fitted on {self.library}) cannot be used here: it was fitted on "
                f"another feature layout ({e}). Fit a metric on this library: fmdistance fit-metric --library LIB "
                "-o FILE"
            ) from None
        want = [str(c) for c in t.columns_]  # type: ignore[attr-defined]
        got = [str(c) for c in cols]
        if got != want:
            extra = [c for c in got if c not in want][:3]
            lacking = [c for c in want if c not in got][:3]
            rigs = sorted(set(as_table(table).meta["skeleton"].astype(str)))
            what = (
                f"only here: {', '.join(extra) or '-'}; only there: {', '.join(lacking) or '-'}"
                if extra or lacking else "the same features in another order"
            )  # fmt: skip
            raise FMDistanceError(
                f"{where} was fitted on another feature layout: {self.feature_set} on {self.library} (rig "
                f"{t.skeleton_signature_ or 'several'}) has {len(want)} features, this library (rig "  # type: ignore[attr-defined]
                f"{', '.join(rigs)}) {len(got)}: {what}. Fit a metric on this library: fmdistance fit-metric "
                "--library LIB -o FILE"
            )
        notes = []
        if library_fingerprint(as_table(table)) != self.fingerprint:
            notes.append(
                f"{where} was fitted on another library ({self.library}, {self.n_entries} entries); its "
                "normalisation and projection are that library's"
            )
        return notes

    # ------------------------------------------------------------------ file
    def to_dict(self) -> dict:
        t = self.transformer
        m: LinearMetric = t.metric_  # type: ignore[attr-defined]
        lay: Layout = t.layout_  # type: ignore[attr-defined]
        return {
            "format": METRIC_FORMAT,
            "version": _VERSION,
            "fmdistance": __version__,
            "written_at": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "metric": "lda",
            "feature_set": self.feature_set,
            "body_map": None if t.body_map is None else str(t.body_map),  # type: ignore[attr-defined]
            "unmapped": t.unmapped,  # type: ignore[attr-defined]
            "library": self.library,
            "library_fingerprint": self.fingerprint,
            "layout_fingerprint": self.layout_fingerprint,
            "n_entries": self.n_entries,
            "skeleton_signature": t.skeleton_signature_,  # type: ignore[attr-defined]
            "layout": {"mode": lay.mode, "signature": lay.signature, "canonical": list(lay.canonical)},
            "columns": [str(c) for c in t.columns_],  # type: ignore[attr-defined]
            "mean": t.mean_.tolist(),  # type: ignore[attr-defined]
            "scale": t.scale_.tolist(),  # type: ignore[attr-defined]
            "classes": list(m.classes),
            "lda_mean": m.mean.tolist(),
            "components": m.components.tolist(),
            "notes": list(t.notes_),  # type: ignore[attr-defined]
        }

    def save(self, path: str | os.PathLike) -> Path:
        """Writes the metric atomically (JSON) and returns the path."""
        from ..io.writers import atomic_write  # lazy: loads scipy, sklearn

        target = Path(path)
        try:
            with atomic_write(target) as f:
                json.dump(self.to_dict(), f)
                f.write("\n")
        except OSError as e:
            raise FMDistanceError(f"cannot write the metric file {target}: {e.strerror or e}") from e
        return target

    @classmethod
    def load(cls, path: str | os.PathLike) -> SavedMetric:
        """Reads a file written by :meth:`save` (``fmdistance fit-metric``)."""
        from ._transformer import FMDistance  # lazy: loads scipy, sklearn

        p = Path(path)
        try:
            d = json.loads(p.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise FMDistanceError(f"metric file {p} does not exist") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise FMDistanceError(f"{p} is not a metric file written by fmdistance fit-metric ({e})") from None
        if not isinstance(d, dict) or d.get("format") != METRIC_FORMAT:
            raise FMDistanceError(f"{p} is not a metric file written by fmdistance fit-metric")
        if d.get("version") != _VERSION:
            raise FMDistanceError(f"{p}: metric file version {d.get('version')} is not {_VERSION}; fit it again")
        try:
            t = FMDistance(feature_set=d["feature_set"], body_map=d["body_map"], unmapped=d["unmapped"], metric="lda")
            t.spec_ = parse_feature_set(d["feature_set"])
            t.mean_ = np.asarray(d["mean"], dtype=float)
            t.scale_ = np.asarray(d["scale"], dtype=float)
            t.columns_ = np.asarray(d["columns"], dtype=object)
            comp = np.asarray(d["components"], dtype=float).reshape(len(t.columns_), -1)
            t.metric_ = LinearMetric(comp, np.asarray(d["lda_mean"], dtype=float), tuple(d["classes"]))
            t.feature_names_out_ = np.asarray([f"lda{i}" for i in range(comp.shape[1])], dtype=object)
            t.skeleton_signature_ = d["skeleton_signature"]
            lay = d["layout"]
            t.layout_ = Layout(lay["mode"], lay["signature"], tuple(lay["canonical"]))
            t.notes_ = list(d.get("notes", []))
            if not (len(t.mean_) == len(t.scale_) == len(t.columns_) == len(t.metric_.mean)):
                raise ValueError("array lengths differ")
        except (KeyError, TypeError, ValueError) as e:
            raise FMDistanceError(f"{p}: the metric file is damaged ({e})") from None
        return cls(t, str(d["library"]), str(d["library_fingerprint"]), int(d["n_entries"]))


def fit_metric(
    table: ProfileTable,
    feature_set: str = "plus-LOG-cons-nqua-norm",
    *,
    library: str | os.PathLike = "",
    body_map=None,
    unmapped: str = "drop",
) -> SavedMetric:
    """Fits ``metric="lda"`` on the labelled entries of a library (normalisation on all of them).

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> kinds = [k for k in ("walk", "run", "wave") for _ in range(4)]
    >>> ps = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    >>> m = fit_metric(ProfileTable.from_profiles(ps, labels=kinds), "61-LOG-cons-nqua-norm")
    >>> m.transformer.metric_.components.shape, m.n_entries
    ((61, 2), 12)
    """
    from ._transformer import FMDistance  # lazy: loads scipy, sklearn

    sub, _kept, _notes = select_entries(table, feature_set, body_map=body_map)
    t = FMDistance(feature_set=feature_set, body_map=body_map, unmapped=unmapped, metric="lda").fit(sub)
    return SavedMetric(t, str(library), library_fingerprint(sub), len(sub))
