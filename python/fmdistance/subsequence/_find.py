"""``find``: the windows of a library's takes that best match a query, one hit per event.

A query (a file, a library entry, or ``ENTRY@START-END`` in seconds: a piece of an entry) becomes
one energy vector; the windows compared with it are as long as the query (in blocks of the
library's grid; or the configured length nearest its duration, or the length asked for), at every
block of every take; a take shorter than that is compared over its whole length (one window, its
hit's ``match`` says ``"whole take"``). Features and normalisation are the take features' (``norm``
z-scaling fitted on the library's windows of that length only, never on the query). Search is exact
(brute force over all windows); hits of one take never overlap by more than ``overlap`` of the
window length (greedy non-maximum suppression), so one event is one hit.

Positions are on the library's grid: a window starts at a block (``grid_s``, 0.25 s unless the
library was indexed with another ``--window-hop``; every hit carries it), and a query piece is read
from the block nearest each of its ends (``attrs["query_span"]``). Ties are broken by the library
row (:attr:`WindowSearch.table_` order), then the start. A piece of an entry (or a whole entry) as
the query leaves out the windows of its own take that overlap it (the whole take for a whole entry:
trivial matches), and says how many (``attrs["n_excluded"]``; ``keep_self=True`` keeps them).

The module is long because it is one thing: :class:`WindowSearch` (about 540 lines) is one
estimator whose fit, query and hit methods share its state; the few helpers around it serve only it.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import FMDistanceError
from ..features._bodymap import resolve_overrides
from ..features._compute import Layout, _check_unmapped, _fit_layout, normalisation, select_entries
from ..features._names import parse_feature_set
from ..library import Library
from ..library._windows import check_lengths, read_windows, windows_path
from ..motion import Skeleton
from ..profile import EnergyProfile, min_frames
from ..search import select_skeleton
from ..table import ROOT_COLUMNS
from ._features import check_energy_set, energy_features, extent_energies, window_energies

__all__ = ["WindowSearch", "parse_query", "Query", "EXACT_LIMIT"]

#: Up to this many windows the search is exact brute force (it is also exact above: find never searches
#: approximately).
EXACT_LIMIT = 100_000
#: Window lengths whose features are kept between queries (each query length is one).
_KEEP_LENGTHS = 4
_PIECE = re.compile(r"^(?P<entry>.+)@(?P<a>[^@]*)-(?P<b>[^@-]*)$")
_NUMBER = re.compile(r"^\s*\d+(\.\d*)?\s*$|^\s*\.\d+\s*$")


def parse_query(text: str) -> tuple[str, float | None, float | None]:
    """``"ENTRY@START-END"`` -> (entry, start, end) in seconds; anything without ``@`` -> (text, None, None).

    Raises
    ------
    FMDistanceError
        For an ``@`` piece that is not two numbers of seconds with start < end.

    Examples
    --------
    >>> parse_query("02_01@1.5-4")
    ('02_01', 1.5, 4.0)
    >>> parse_query("walk.bvh")
    ('walk.bvh', None, None)
    """
    text = str(text)
    if "@" not in text or Path(text).is_file():
        return text, None, None
    m = _PIECE.match(text)
    if m is None or not _NUMBER.match(m["a"]) or not _NUMBER.match(m["b"]):
        raise FMDistanceError(
            f"query {text!r}: a piece of an entry is written ENTRY@START-END with START and END in seconds, "
            "e.g. 02_01@1.5-4"
        )
    a, b = float(m["a"]), float(m["b"])
    if not a < b:
        raise FMDistanceError(f"query {text!r}: the piece must end after it starts ({a:g} s to {b:g} s)")
    return m["entry"], a, b


@dataclass
class Query:
    """A query's energies, its skeleton and how long it is."""

    euler: np.ndarray
    quaternion: np.ndarray
    root: np.ndarray
    skeleton: Skeleton
    body: Skeleton
    up: str
    duration: float
    what: str
    entry: int | None = None
    span: tuple[float, float] | None = None
    profile: EnergyProfile | None = None
    #: Seconds of velocities (frames less the smoothing window M, ``filter_frames``), what windows are measured in.
    velocity_s: float | None = None
    #: For a piece of an entry: its first block and the block after its last, in the entry's blocks.
    blocks: tuple[int, int] | None = None


@dataclass
class _Length:
    """The windows of one length: features (normalised), take row, first block and blocks of each (a take
    shorter than ``n_blocks`` has one window, all of it)."""

    n_blocks: int
    features: np.ndarray
    take: np.ndarray
    start: np.ndarray
    mean: np.ndarray
    scale: np.ndarray
    layout: Layout | None = None
    notes: list[str] = field(default_factory=list)
    sq_norms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    n_takes: int = 0
    length: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    n_whole: int = 0


class WindowSearch:
    """Subsequence search: the windows of a library's takes nearest to a query.

    Parameters
    ----------
    feature_set : str
        An energy feature set (``61-LOG-cons-nqua-norm`` by default; POS sets are not made of
        energies). ``norm`` z-scales on the windows of each length.
    lengths : sequence of float, optional
        Window lengths in seconds to choose from (the one nearest a query's duration, on a log
        scale); default: the library's ``windows`` setting, else the query's own length (on the grid).
    overlap : float
        Largest fraction of the window length two hits of one take may share (0: none).
    refine : bool
        Refine each hit's extent (default True): after the search at one window length, each of the
        best windows moves its start and end, block by block, to the extent nearest the query (its
        energies' features under the search length's normalisation) among those of one to two query
        durations (and the search length) that keep at least half of the window or of themselves in
        it; hits are then ranked by that distance and kept apart as before. A hit so covers the event
        rather than a window-sized piece of it. Extents shorter than the query are not tried: their
        mean energies are noisier and match wrong places by chance. False: every hit is one window of
        the search length.
    keep_self : bool
        Keep the windows of the query's own take that overlap the query (a piece of an entry, or a
        whole entry: its whole take). Default False: they are left out, and the answer says how many
        (``attrs["n_excluded"]``).
    body_map, unmapped
        As for :class:`~fmdistance.search.MotionSearch`.
    skeleton : str, optional
        Search only the entries of this skeleton signature (a unique prefix is enough).

    Attributes
    ----------
    library_ : Library
    table_ : ProfileTable
        The entries searched (those with windows that the feature set can compare).
    blocks_ : list of WindowBlocks
        The blocks of each entry of :attr:`table_`.
    hop_ : float
        Seconds per block.
    notes_ : list of str

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.library import index_library
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = synthetic.write_demo_library(d / "takes", per_class=1)
    >>> _ = index_library([d / "takes"], d / "lib.fmd", label_pattern=r"(?P<label>[a-z]+)_\\d+")
    >>> s = WindowSearch().fit(d / "lib.fmd")
    >>> hits = s.find("run_01@1-3", k=3, keep_self=True)
    >>> top = hits.iloc[0]
    >>> top["name"], float(top["start_s"]), round(float(top["distance"]), 3), float(top["grid_s"])
    ('run_01', 1.0, 0.0, 0.25)
    >>> s.find("run_01@1-3", k=3).attrs["n_excluded"] > 0  # by default the piece does not find itself
    True
    """

    def __init__(
        self,
        *,
        feature_set: str = "61-LOG-cons-nqua-norm",
        lengths=None,
        overlap: float = 0.0,
        refine: bool = True,
        keep_self: bool = False,
        body_map=None,
        unmapped: str = "drop",
        skeleton: str | None = None,
    ):
        self.feature_set = feature_set
        self.skeleton = skeleton
        self.lengths = lengths
        self.overlap = overlap
        self.refine = refine
        self.keep_self = keep_self
        self.body_map = body_map
        self.unmapped = unmapped

    # ------------------------------------------------------------------ fitting

    def fit(self, library) -> WindowSearch:
        """Reads the library (a path or a :class:`~fmdistance.library.Library`) and its window blocks.

        Raises
        ------
        FMDistanceError
            When the library has no windows (indexed before they were stored, or with
            ``--window-hop 0``), saying how to add them.
        """
        lib = library if isinstance(library, Library) else Library.open(library)
        self.library_ = lib
        self.spec_ = parse_feature_set(self.feature_set)
        check_energy_set(self.spec_)
        if not 0.0 <= float(self.overlap) < 1.0:
            raise FMDistanceError(f"overlap must be a fraction in [0, 1), got {self.overlap!r}")
        if lib.path is None:
            raise FMDistanceError("the library has no file, so no windows beside it: save and index it first")
        blocks, meta = read_windows(lib.path)
        table = lib.table()
        self._full, self._all_blocks = table, blocks
        if not blocks:
            raise FMDistanceError(
                f"{lib.path} has no window profiles (no {windows_path(lib.path).name} beside it: indexed with an "
                "fmdistance before subsequence search, or with --window-hop 0). Add them by indexing again: "
                f"fmdistance index {' '.join(map(str, lib.settings.get('roots') or ['FOLDERS']))} -o {lib.path} "
                "(each take is read once more)"
            )
        shas = table.meta["sha256"].tolist() if "sha256" in table.meta else [None] * len(table)
        have = [i for i, (p, s) in enumerate(zip(table.meta["path"], shas, strict=True))
                if p in blocks and blocks[p].sha256 == s and blocks[p].n_blocks > 0]  # fmt: skip
        self.notes_: list[str] = []
        if len(have) < len(table):
            self.notes_.append(
                f"{len(table) - len(have)} of {len(table)} entries have no windows (too short, with gaps, or changed "
                "since the windows were written: index again) and are not searched"
            )
        if not have:
            raise FMDistanceError(f"no entry of {lib.path} has windows: index the library again")
        table = table.subset(have)
        if self.skeleton:
            table = select_skeleton(table, self.skeleton)
        table, kept, notes = select_entries(table, self.spec_, body_map=self.body_map)
        self.notes_ += notes
        self.table_ = table
        self.blocks_ = [blocks[p] for p in table.meta["path"]]
        self.hop_ = float(meta.get("window_hop") or self.blocks_[0].hop_seconds)
        lengths = self.lengths if self.lengths is not None else lib.settings.get("windows")
        #: None: each query's own length
        self.lengths_ = check_lengths(lengths)
        self.overrides_ = resolve_overrides(self.body_map)
        self.unmapped_ = _check_unmapped(self.unmapped)
        self.layout_, notes = _fit_layout(table, self.spec_, self.overrides_, self.unmapped_)
        self.notes_ += notes
        self.n_frames_ = int(sum(b.n_blocks * b.hop_frames for b in self.blocks_))
        self._cache: dict[tuple[int, str | None, Layout | None], _Length] = {}
        self._prefix: dict[tuple, dict] = {}  # prefix sums per rig group, shared by all lengths
        self._extent_ctx: tuple = (None,)  # what refining needs per rig group (see _extent_distances)
        return self

    def _groups(self) -> dict[tuple[str, str], np.ndarray]:
        """Entries that share a skeleton signature (and, for ``est``, a body)."""
        meta = self.table_.meta
        sig = meta["skeleton"].astype(str).to_numpy()
        key = meta["skeleton_key"].astype(str).to_numpy() if self.spec_.weights == "est" else np.full(len(meta), "")
        out: dict[tuple[str, str], list[int]] = {}
        for i, g in enumerate(zip(sig, key, strict=True)):
            out.setdefault(g, []).append(i)
        return {g: np.asarray(v) for g, v in out.items()}

    def windows(self, n_blocks: int, signature: str | None = None, layout: Layout | None = None) -> _Length:
        """The features of every window of ``n_blocks`` blocks (computed once per length); a per-channel
        set compares the takes of one skeleton ``signature`` (default: the library's only one). ``layout``:
        another layout of a cross-rig set (default: the one fitted on the library)."""
        sigs = list(dict.fromkeys(self.table_.meta["skeleton"].astype(str)))
        if not self.spec_.cross_skeleton:
            signature = signature or sigs[0]
            if signature not in sigs:
                raise FMDistanceError(
                    f"{self.spec_.name} compares channel by channel, and no take of the library has the query's "
                    f"skeleton ({signature}): use a set that works across rigs (3, 4, 29 or 31)"
                )
        else:
            signature = None
        key = (n_blocks, signature, layout)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        parts, takes, starts, sizes = [], [], [], []
        ups = self.table_.meta["up_axis"].astype(str).str.lower().to_numpy() if "up_axis" in self.table_.meta else None
        if layout is None:
            layout = self.layout_ if signature is None else Layout("channels", signature)
        n_whole = 0
        for (sig, _key), idx in self._groups().items():
            if signature is not None and sig != signature:
                continue
            need = ("quaternion" if self.spec_.quaternion else "euler", "root")
            group = [self.blocks_[i] for i in idx]
            cache = self._prefix.setdefault((sig, _key, id(self.blocks_)), {})
            w = window_energies(group, n_blocks, need=need, prefix=cache)
            size = np.full(len(w.take), n_blocks, dtype=np.int64)
            nb = np.array([b.n_blocks for b in group], dtype=np.int64)
            short = np.flatnonzero((nb < n_blocks) & (nb > 0))
            if len(short):  # a take shorter than the window: compared over its whole length
                e = extent_energies(group, short, np.zeros(len(short), dtype=np.int64), nb[short], need=need,
                                    prefix=cache)  # fmt: skip
                for what in ("euler", "quaternion", "root"):
                    a, b = getattr(w, what), getattr(e, what)
                    setattr(w, what, np.concatenate([a, b]) if len(b) else a)
                w.take = np.concatenate([w.take, short])
                w.start = np.concatenate([w.start, np.zeros(len(short), dtype=np.int64)])
                size = np.concatenate([size, nb[short]])
                n_whole += len(short)
            if not len(w.euler):
                w.euler = np.zeros_like(w.quaternion)
            if not len(w.quaternion):
                w.quaternion = w.euler
            if not len(w.take):
                continue
            rows = idx[w.take]
            skel = self.table_.skeletons[sig]
            body = self.table_.bodies_of(idx[:1])[0] if self.spec_.weights == "est" else None
            up = ups[rows] if ups is not None else ["y"] * len(rows)
            x = energy_features(skel, self.spec_, self.overrides_, self.unmapped_, w.euler, w.quaternion, w.root,
                                list(up), layout, [body] * len(rows) if body is not None else None)  # fmt: skip
            parts.append(x)
            takes.append(rows)
            starts.append(w.start)
            sizes.append(size)
        if not parts:
            raise FMDistanceError(f"no take of the library has windows of {n_blocks * self.hop_:g} s to compare")
        x = np.concatenate(parts)
        take, start, size = np.concatenate(takes), np.concatenate(starts), np.concatenate(sizes)
        order = np.lexsort((start, take))  # by library row, then start: the tie rule
        x, take, start, size = x[order], take[order], start[order], size[order]
        if self.spec_.normalized:  # fitted on the library's windows only
            mean, scale = normalisation(x)
        else:
            mean, scale = np.zeros(x.shape[1]), np.ones(x.shape[1])
        feats = ((x - mean) / scale).astype(np.float32)
        out = _Length(n_blocks, np.ascontiguousarray(feats), take, start, mean, scale, layout=layout, length=size,
                      n_whole=n_whole)  # fmt: skip
        out.sq_norms = np.einsum("ij,ij->i", out.features, out.features, dtype=np.float64)
        out.n_takes = int(np.unique(out.take).size)
        if key[2] is not None:
            out.notes.append(f"the query's rig is not in the library: {self.spec_.name} compares them on the "
                             f"{len(layout.canonical)} canonical joints both have")  # fmt: skip
        if signature is not None and len(sigs) > 1:
            out.notes.append(f"{self.spec_.name} compares channel by channel: only the takes of skeleton {signature} "
                             f"({int(np.unique(out.take).size)} of {len(self.table_)}) are searched")  # fmt: skip
        if len(self._cache) >= _KEEP_LENGTHS:  # the oldest length goes
            self._cache.pop(next(iter(self._cache)))
        self._cache[key] = out
        return out

    # ------------------------------------------------------------------ queries

    def _entry_query(self, i: int, span: tuple[float, float] | None, what: str) -> Query:
        t = self._full
        meta = t.meta.iloc[i]
        skel = t.skeletons[str(meta["skeleton"])]
        body = t.bodies_of([i])[0]
        up = str(meta.get("up_axis") or "y").lower()
        if span is None:
            root = np.array([meta[c] for c in ROOT_COLUMNS], dtype=float)
            if not np.all(np.isfinite(root)):
                root = np.zeros(3)
            dur = float(meta["duration"])
            fps = float(meta["fps"]) if "fps" in meta and np.isfinite(meta["fps"]) else 0.0
            tb = meta.get("time_base") if isinstance(meta.get("time_base"), str) else "paper"
            m = min_frames(fps, tb) - 1 if fps > 0 else 5  # the smoothing window: velocities are frames - m
            return Query(np.asarray(t.euler[i]), np.asarray(t.quaternion[i]), root, skel, body, up, dur, what, entry=i,
                         velocity_s=max(dur - (m - 1) / fps, 0.0) if fps > 0 else dur)  # fmt: skip
        path = meta["path"]
        b = self._all_blocks.get(path)
        if b is None or b.n_blocks == 0 or b.sha256 != meta.get("sha256"):
            raise FMDistanceError(f"entry {meta['name']!r} has no windows, so no piece of it can be a query")
        a_s, b_s = span
        dur = (b.start_frame + b.n_blocks * b.hop_frames + b.filter_frames - 1) / b.fps
        if a_s >= dur:
            raise FMDistanceError(f"query {what!r}: entry {meta['name']!r} is {dur:.2f} s long; the piece starts after")
        ja = int(np.clip(round((a_s * b.fps - b.start_frame) / b.hop_frames), 0, b.n_blocks - 1))
        jb = int(np.clip(round((b_s * b.fps - b.start_frame) / b.hop_frames), ja + 1, b.n_blocks))
        nv = (jb - ja) * b.hop_frames
        e = b.euler[ja:jb].astype(np.float64).sum(axis=0) / nv
        q = b.quaternion[ja:jb].astype(np.float64).sum(axis=0) / nv
        r = b.root[ja:jb].astype(np.float64).sum(axis=0) / nv
        start = (b.start_frame + ja * b.hop_frames) / b.fps
        return Query(e, q, r, skel, body, up, nv / b.fps, what, entry=i, span=(start, start + nv / b.fps),
                     velocity_s=nv / b.fps, blocks=(ja, jb))  # fmt: skip

    def query_of(self, query, **read) -> Query:
        """A :class:`Query` from a profile, an entry index, a file, an entry name or ``ENTRY@START-END``."""
        from ..search import resolve_query  # lazy: 4 more modules at import

        if isinstance(query, EnergyProfile):
            return _profile_query(query, str(query.path or "motion"))
        if isinstance(query, int | np.integer) and not isinstance(query, bool):
            n = len(self._full)
            if not 0 <= int(query) < n:
                raise FMDistanceError(f"entry {int(query)} is out of range: the library has {n} entries")
            return self._entry_query(int(query), None, f"entry {int(query)}")
        if not isinstance(query, str | os.PathLike):
            raise FMDistanceError(f"a query is a file, an entry name or ENTRY@START-END, got {type(query).__name__}")
        text = os.fspath(query)
        entry, a, b = parse_query(text)
        hit = resolve_query(self._full, entry, **read)
        if isinstance(hit, int):
            return self._entry_query(hit, (a, b) if a is not None else None, text)
        if a is not None:
            raise FMDistanceError(f"query {text!r}: {entry} is a file, not a library entry; ENTRY@START-END takes an "
                                  "entry of the library (index the file, or cut it)")  # fmt: skip
        return _profile_query(hit, text)

    def length_for(self, duration: float, length: float | None = None) -> int:
        """Blocks per window: ``length`` seconds, else the configured length nearest ``duration``, else
        ``duration`` itself (seconds of velocities), on the grid. Takes shorter than it are compared whole."""
        if length is not None:
            if not (isinstance(length, int | float) and math.isfinite(length) and length > 0):
                raise FMDistanceError(f"length must be a number of seconds > 0, got {length!r}")
            return max(1, _n_blocks(float(length), self.hop_))
        if not self.lengths_:
            return max(1, _n_blocks(duration, self.hop_))
        best = min(self.lengths_, key=lambda s: abs(math.log(s / max(duration, 1e-9))))
        return max(1, _n_blocks(best, self.hop_))

    def _layout_for(self, q: Query) -> Layout | None:
        """For a query of a rig the library lacks under a cross-rig set: the canonical joints both have."""
        sigs = set(self.table_.meta["skeleton"].astype(str))
        if not self.spec_.cross_skeleton or q.skeleton.signature in sigs:
            return None
        if q.profile is None:
            return None
        from ..table import ProfileTable  # lazy: 4 more modules at import

        both = self.table_.concat(ProfileTable.from_profiles([q.profile]))
        layout, _notes = _fit_layout(both, self.spec_, self.overrides_, self.unmapped_)
        return layout

    def _query_features(self, q: Query, win: _Length) -> np.ndarray:
        layout = win.layout or self.layout_
        x = energy_features(q.skeleton, self.spec_, self.overrides_, self.unmapped_, q.euler[None], q.quaternion[None],
                            q.root[None], [q.up], layout, [q.body])  # fmt: skip
        if x.shape[1] != win.features.shape[1]:
            raise FMDistanceError(
                f"the query gives {x.shape[1]} features under {self.spec_.name}, the library's windows "
                f"{win.features.shape[1]}: its rig does not map onto the library's"
            )
        return ((x[0] - win.mean) / win.scale).astype(np.float32)

    def find(
        self,
        query,
        k: int = 10,
        *,
        length: float | None = None,
        refine: bool | None = None,
        keep_self: bool | None = None,
        **read,
    ) -> pd.DataFrame:
        """The ``k`` best windows of the library for ``query``, one per event.

        Parameters
        ----------
        query : EnergyProfile, int, path-like or str
            A profile, an entry index, a motion file, an entry name, or ``"ENTRY@START-END"`` (seconds).
        k : int
        length : float, optional
            Window length in seconds of the search (default: the query's own length, or of the
            configured lengths the nearest it). Takes shorter than it are compared whole.
        refine : bool, optional
            Refine each hit's extent (default: the ``refine`` the search was made with); see the class.
        keep_self : bool, optional
            Keep the windows of the query's own take that overlap it (default: the search's ``keep_self``).
        **read
            ``fps``, ``asf``, ``skip_frames``, ``up_axis``, ``keep_leading_frames`` for a query file.

        Returns
        -------
        DataFrame
            ``rank, name, label, path, start_s, end_s, start_frame, end_frame, length_s, distance, match,
            grid_s, search, index`` (``index``: the row of :attr:`table_`; frames are 0-based file frames,
            ``end_frame`` the last one the hit's energies use; ``length_s`` the hit's length, which
            refinement varies; ``match`` is ``"window"``, or ``"whole take"`` for a take shorter than
            the window, compared over all of it; ``grid_s`` the step of the starts and lengths, in
            seconds; ``search`` is ``"exact"``). Hits are ordered by distance, then library row, then
            start. ``attrs`` holds the query's duration, its span on the grid (``query_span``), the
            window length (``window_s``), ``grid_s``, whether extents were refined (``refined``), how
            many windows of the query's own take were left out (``n_excluded``) and notes.
        """
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
            raise FMDistanceError(f"k must be a whole number >= 1, got {k!r}")
        q = self.query_of(query, **read)
        n = self.length_for(q.velocity_s if q.velocity_s is not None else q.duration, length)
        win = self.windows(n, q.skeleton.signature, self._layout_for(q))
        qf = self._query_features(q, win)
        # |x - q|^2 = |x|^2 - 2 x.q + |q|^2 (one matrix-vector product), then exact for the hits
        d2 = win.sq_norms - 2.0 * (win.features @ qf).astype(np.float64) + float(qf.astype(np.float64) @ qf)
        keep_self = self.keep_self if keep_self is None else bool(keep_self)
        excluded, n_excluded = None, 0
        if q.entry is not None and not keep_self:  # trivial matches: the query's own take where it overlaps it
            own = np.flatnonzero(self._meta_arrays()["path"] == self._full.meta["path"].iloc[q.entry])
            if len(own):
                a, b = q.blocks if q.blocks is not None else (0, np.iinfo(np.int64).max)
                excluded = (int(own[0]), int(a), int(b))
                hit = (win.take == own[0]) & (win.start < b) & (win.start + win.length > a)
                n_excluded = int(hit.sum())
                d2[hit] = np.inf
            if not np.isfinite(d2).any():
                raise FMDistanceError(f"{q.what}: no other window to compare it with (keep_self=True "
                                      "keeps its own take's)")  # fmt: skip
        refine = self.refine if refine is None else refine
        want = int(k) * (2 if refine else 1)  # refined hits may grow into one another: some spare
        while True:
            picks = _suppress(d2, win.take, win.start, n, want, float(self.overlap))
            diff = win.features[picks].astype(np.float64) - qf.astype(np.float64)
            exact = np.einsum("ij,ij->i", diff, diff)
            rows, starts, lengths = win.take[picks], win.start[picks].astype(np.int64), win.length[picks]
            if not refine:
                break
            starts, lengths, exact = self._refine(q, qf, win, n, rows, starts, lengths, exact, excluded)
            keep = _distinct(rows, starts, lengths, exact, float(self.overlap))
            if len(keep) >= k or len(picks) < want:
                rows, starts, lengths, exact = rows[keep], starts[keep], lengths[keep], exact[keep]
                break
            want *= 2
        order = np.lexsort((starts, rows, exact))[: int(k)]  # distance, then library row, then start
        out = self._frame(rows[order], starts[order], lengths[order], exact[order], win, n, q)
        out.attrs["refined"] = bool(refine)
        out.attrs["n_excluded"] = n_excluded
        if n_excluded:
            what = "its own take" if q.blocks is None else "its own take that overlap it"
            out.attrs["notes"] = out.attrs["notes"] + [
                f"{n_excluded} window{'s' if n_excluded != 1 else ''} of {what} left out (trivial matches; "
                "keep_self=True or --keep-self keeps them)"
            ]
        return out

    def _extent_distances(self, qf: np.ndarray, win: _Length, rows: np.ndarray, starts: np.ndarray,
                          lengths: np.ndarray) -> np.ndarray:  # fmt: skip
        """Squared distances to the query's features of windows of any lengths (``starts``, ``lengths`` in
        blocks of the takes ``rows``), normalised as the windows of ``win``."""
        out = np.full(len(rows), np.inf)
        key = (id(self.table_), id(self.blocks_))
        if getattr(self, "_extent_ctx", (None,))[0] != key:  # what every call needs, once per fitted library
            meta = self.table_.meta
            ups = meta["up_axis"].astype(str).str.lower().to_numpy() if "up_axis" in meta else np.full(len(meta), "y")
            groups = []
            for (sig, gkey), idx in self._groups().items():
                pos = np.full(len(meta), -1, dtype=np.int64)
                pos[idx] = np.arange(len(idx))
                body = self.table_.bodies_of(idx[:1])[0] if self.spec_.weights == "est" else None
                groups.append((sig, pos, [self.blocks_[i] for i in idx],
                               self._prefix.setdefault((sig, gkey, id(self.blocks_)), {}), body))  # fmt: skip
            self._extent_ctx = (key, ups, groups)
        _key, ups, groups = self._extent_ctx
        need = ("quaternion" if self.spec_.quaternion else "euler", "root")
        for sig, pos, blocks, cache, body in groups:
            sel = np.flatnonzero(pos[rows] >= 0)
            if not len(sel):
                continue
            w = extent_energies(blocks, pos[rows[sel]], starts[sel], lengths[sel], need=need, prefix=cache)
            if not len(w.euler):
                w.euler = np.zeros_like(w.quaternion)
            if not len(w.quaternion):
                w.quaternion = w.euler
            x = energy_features(self.table_.skeletons[sig], self.spec_, self.overrides_, self.unmapped_, w.euler,
                                w.quaternion, w.root, list(ups[rows[sel]]), win.layout or self.layout_,
                                [body] * len(sel) if body is not None else None)  # fmt: skip
            diff = (x - win.mean) / win.scale - qf.astype(np.float64)
            out[sel] = np.einsum("ij,ij->i", diff, diff)
        return out

    def _refine(self, q: Query, qf: np.ndarray, win: _Length, n: int, rows: np.ndarray, starts: np.ndarray,
                lengths: np.ndarray, d2: np.ndarray,
                excluded: tuple[int, int, int] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
        """Each hit's extent (first block, blocks) of 1 to 2 query durations nearest the query, keeping half
        of the window or of itself in the window: a coarse grid of starts and lengths around it, then finer
        grids down to one block. ``excluded``: (row, first block, block after the last) no extent may overlap."""
        size = np.array([self.blocks_[i].n_blocks for i in rows], dtype=np.int64)
        qn = max(1, _n_blocks(q.velocity_s if q.velocity_s is not None else q.duration, self.hop_))
        lo, hi = min(n, max(1, qn)), max(n, 2 * qn)
        length0 = np.asarray(lengths, dtype=np.int64)
        a, m, best = starts.copy(), length0.copy(), d2.copy()

        def improve(da: np.ndarray, db: np.ndarray) -> bool:
            """Tries every hit moved by each (start, end) shift in blocks; keeps the nearest."""
            na = (a[:, None] + da[None, :]).ravel()
            nm = (m[:, None] - da[None, :] + db[None, :]).ravel()
            who = np.repeat(np.arange(len(rows)), len(da))
            inside = np.minimum(na + nm, (starts + length0)[who]) - np.maximum(na, starts[who])
            ok = (na >= 0) & (nm >= lo) & (nm <= hi) & (na + nm <= size[who])
            ok &= 2 * inside >= np.minimum(nm, length0[who])
            if excluded is not None:
                ok &= ~((rows[who] == excluded[0]) & (na < excluded[2]) & (na + nm > excluded[1]))
            d = np.full(len(na), np.inf)
            d[ok] = self._extent_distances(qf, win, rows[who[ok]], na[ok], nm[ok])
            d = d.reshape(len(rows), len(da))
            j = np.argmin(d, axis=1)
            better = d[np.arange(len(rows)), j] < best - 1e-12
            a[better] = na.reshape(len(rows), -1)[better, j[better]]
            m[better] = nm.reshape(len(rows), -1)[better, j[better]]
            best[better] = d[better, j[better]]
            return bool(better.any())

        reach = max(n, qn)
        step = max(1, math.ceil(max(reach, hi - lo) / 8))
        shifts = np.arange(-reach, reach + 1, step)
        ends = np.arange(lo, hi + 1, step) - n  # lengths lo..hi, from each start
        da, dl = np.meshgrid(shifts, ends, indexing="ij")
        improve(da.ravel(), (da + dl).ravel())
        s5 = np.arange(-2, 3)
        fa, fb = (v.ravel() for v in np.meshgrid(s5, s5, indexing="ij"))  # start and end each moved by 0-2 steps
        while True:
            step = max(1, step // 2)
            for _ in range(4 if step > 1 else 8):  # at this step, until nothing nearer
                if not improve(fa * step, fb * step):
                    break
            if step == 1:
                return a, m, best

    def _meta_arrays(self) -> dict[str, np.ndarray]:
        """name, label and path of :attr:`table_` as arrays (pandas row lookups are slow)."""
        key = id(self.table_)
        if getattr(self, "_meta", (None,))[0] != key:
            self._meta = (key, {c: self.table_.meta[c].to_numpy(dtype=object) for c in ("name", "label", "path")
                                if c in self.table_.meta})  # fmt: skip
        return self._meta[1]

    def _frame(self, rows: np.ndarray, starts: np.ndarray, lengths: np.ndarray, d2: np.ndarray, win: _Length, n: int,
               q: Query) -> pd.DataFrame:  # fmt: skip
        hop = np.array([self.blocks_[i].hop_frames for i in rows], dtype=np.int64)
        first = np.array([self.blocks_[i].start_frame for i in rows], dtype=np.int64)
        fps = np.array([self.blocks_[i].fps for i in rows], dtype=float)
        start_frame = first + starts * hop
        filt = np.array([self.blocks_[i].filter_frames for i in rows], dtype=np.int64)
        end_frame = start_frame + lengths * hop + filt - 1
        cols: dict[str, Any] = {"rank": np.arange(1, len(rows) + 1)}
        cols |= {c: values[rows] for c, values in self._meta_arrays().items()}
        size = np.array([self.blocks_[i].n_blocks for i in rows], dtype=np.int64)
        whole = (size < n) & (starts == 0) & (lengths == size)
        cols |= {"start_s": start_frame / fps, "end_s": end_frame / fps, "start_frame": start_frame,
                 "end_frame": end_frame, "length_s": lengths * hop / fps, "distance": np.sqrt(np.maximum(d2, 0.0)),
                 "match": np.where(whole, "whole take", "window").astype(object), "grid_s": hop / fps,
                 "search": np.full(len(rows), "exact", dtype=object), "index": rows}  # fmt: skip
        out = pd.DataFrame(cols)
        notes = self.notes_ + win.notes
        if win.n_whole:
            notes = notes + [f"{win.n_whole} takes shorter than the {n * self.hop_:g} s window are compared over their "
                             "whole length (match: whole take)"]  # fmt: skip
        out.attrs.update(notes=notes, query=q.what, query_duration_s=q.duration, window_s=n * self.hop_,
                         n_windows=int(len(win.take)), n_takes=win.n_takes, search="exact", query_span=q.span,
                         grid_s=self.hop_)  # fmt: skip
        return out


def _n_blocks(seconds: float, hop: float) -> int:
    """Whole blocks nearest ``seconds``: a half goes to the even count (Python's round), also when the
    division leaves float noise (77 velocities / 2 per block is 38.5, not 38.50000000000001)."""
    return round(round(seconds / hop, 9))


def _profile_query(p: EnergyProfile, what: str) -> Query:
    root = np.asarray(p.root_energy if p.root_energy is not None else np.zeros(3), dtype=float)
    m = int(p.filter_frames or 5)  # velocities are frames less the smoothing window (5: profiles made before it)
    return Query(np.asarray(p.euler), np.asarray(p.quaternion), root, p.skeleton, p.skeleton, p.up_axis,
                 float(p.duration), what, profile=p, velocity_s=max(int(p.n_frames) - m, 1) / float(p.fps))  # fmt: skip


def _suppress(d2: np.ndarray, take: np.ndarray, start: np.ndarray, n: int, k: int, overlap: float) -> np.ndarray:
    """Greedy non-maximum suppression: the best window, then the best not overlapping a chosen one of its
    take by more than ``overlap`` of the length, ... until ``k``."""
    gap = max(1, math.ceil(n * (1.0 - overlap) - 1e-9))  # starts closer than this overlap too much
    total = len(d2)
    m = min(total, k * (2 * gap - 1) + k)  # enough candidates: each pick suppresses < 2 gap of them
    while True:
        cand = np.argpartition(d2, m - 1)[:m] if m < total else np.arange(total)
        cand = cand[np.lexsort((cand, d2[cand]))]
        chosen: list[int] = []
        by_take: dict[int, list[int]] = {}
        for c in cand:
            if not np.isfinite(d2[c]):  # left out (the query's own take), and all after it
                break
            t, s = int(take[c]), int(start[c])
            if any(abs(s - o) < gap for o in by_take.get(t, ())):
                continue
            chosen.append(int(c))
            by_take.setdefault(t, []).append(s)
            if len(chosen) == k:
                break
        if len(chosen) == k or m >= total or not np.isfinite(d2[cand[-1]]):
            return np.asarray(chosen, dtype=np.int64)
        m = min(total, 4 * m)


def _distinct(rows: np.ndarray, starts: np.ndarray, lengths: np.ndarray, d2: np.ndarray, overlap: float) -> np.ndarray:
    """The hits (indices, nearest first) that share no more than ``overlap`` of the shorter one's blocks
    with a nearer hit of their take."""
    chosen: list[int] = []
    by_take: dict[int, list[tuple[int, int]]] = {}
    for i in np.argsort(d2, kind="stable"):
        if not np.isfinite(d2[i]):
            break
        t, a, b = int(rows[i]), int(starts[i]), int(starts[i] + lengths[i])
        if any(min(b, e) - max(a, s) > overlap * min(b - a, e - s) + 1e-9 for s, e in by_take.get(t, ())):
            continue
        chosen.append(int(i))
        by_take.setdefault(t, []).append((a, b))
    return np.asarray(chosen, dtype=np.int64)


def find(query, library, k: int = 10, **kwargs: Any) -> pd.DataFrame:
    """One-shot :meth:`WindowSearch.find` (the features of the windows are computed for this query only)."""
    length = kwargs.pop("length", None)
    refine = kwargs.pop("refine", None)
    keep_self = kwargs.pop("keep_self", None)
    read = {key: kwargs.pop(key) for key in ("fps", "asf", "skip_frames", "up_axis", "keep_leading_frames")
            if key in kwargs}  # fmt: skip
    search = WindowSearch(**kwargs).fit(library)
    return search.find(query, k, length=length, refine=refine, keep_self=keep_self, **read)
