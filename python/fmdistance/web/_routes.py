"""The JSON API under ``/api/`` (documented at ``/api/openapi.json``; the API page renders it)."""

from __future__ import annotations

import json
from typing import Annotated

from fastapi import APIRouter, File, Form, HTTPException, Path, Query, Request, Response, UploadFile
from fastapi.concurrency import run_in_threadpool

from .._version import __version__
from ..features import set_names
from . import _models as M
from . import _service as S
from ._state import ID_PATTERN, UPLOAD_PATTERN, CachedJSON, LibraryState, Snapshot

router = APIRouter(prefix="/api")

TakeId = Annotated[str, Path(description="entry id (12 hex digits)", pattern=ID_PATTERN.pattern)]
FeatureSet = Annotated[
    str | None,
    Query(description="feature-set name (default: 61-LOG-cons-nqua-norm, or 31-LOG-cons-nqua-norm across "
          "several skeletons)", max_length=64),
]  # fmt: skip
Skeleton = Annotated[str | None, Query(description="only this skeleton group (a signature prefix)", max_length=64)]
_ERRORS = {400: {"model": M.Problem}, 404: {"model": M.Problem}}


def _state(request: Request) -> LibraryState:
    return request.app.state.fmd


def _snap(request: Request) -> Snapshot:
    return _state(request).snapshot()


def _send(request: Request, cached: CachedJSON, *, compress: bool = True) -> Response:
    """A JSON answer serialised (and gzipped) once. Poses are sent as they are: quantised positions
    shrink little under gzip, and compressing them would cost more time than it saves."""
    if compress and "gzip" in request.headers.get("accept-encoding", ""):
        headers = {"Content-Encoding": "gzip", "Vary": "Accept-Encoding"}
        return Response(cached.gz, media_type="application/json", headers=headers)
    return Response(cached.raw, media_type="application/json", headers={"Content-Encoding": "identity"})


def _known(snap: Snapshot, take_id: str) -> None:
    try:
        snap.row(take_id)
    except KeyError:
        raise HTTPException(404, f"no library entry has the id {take_id!r}") from None


def _has_rotations(snap: Snapshot) -> bool:
    """Whether any rig of the library has rotation channels (else it holds marker takes only)."""
    skeletons = getattr(snap.table, "skeletons", None) or {}
    return not skeletons or any(c.kind == "rotation" for s in skeletons.values() for c in s.channels)


def _colour_columns(snap: Snapshot) -> list[str]:
    cols = ["label", *snap.metadata_columns, "format", "skeleton", "fps", "fps_source", "duration", "n_frames"]
    return [c for c in dict.fromkeys(cols) if c in snap.entries.columns]


@router.get("/library", response_model=M.LibraryInfo, summary="The library: counts, skeletons, feature sets")
def library_info(request: Request):
    state = _state(request)
    snap = state.snapshot()
    e = snap.entries
    ok = int((e["status"] == "ok").sum())
    groups = snap.library.groups()
    return {
        "name": state.path.name,
        "entries": len(e),
        "ok": ok,
        "failed": len(e) - ok,
        "labels": int(e["label"].dropna().nunique()),
        "skeletons": [
            {k: r[k] for k in ("skeleton", "n_joints", "n_channels", "entries", "example")}
            for r in groups.to_dict("records")
        ],
        "metadata_columns": snap.metadata_columns,
        "csv_columns": snap.csv_columns,
        "colour_columns": _colour_columns(snap),
        # every registered family that compares rotations (a marker-only library: the marker sets)
        "feature_sets": list(set_names(rotations=_has_rotations(snap))),
        "default_feature_set": S.default_feature_set(snap.table),
        "map_feature_set": S.MAP_FEATURE_SET,
        "report": state.report.check(),
        "max_upload_bytes": request.app.state.max_upload_bytes,
        "version": __version__,
    }


@router.get("/takes", response_model=M.TakeList, summary="Every entry, failed ones with their error")
def takes(
    request: Request,
    status: Annotated[str | None, Query(description="only 'ok' or 'failed' entries", pattern="^(ok|failed)$")] = None,
    label: Annotated[str | None, Query(description="only entries of this label ('' for unlabelled)")] = None,
    q: Annotated[str | None, Query(description="only entries whose name, path, error or metadata has this")] = None,
    where: Annotated[list[str] | None, Query(
        description="only entries whose metadata column has this value: COLUMN=VALUE (repeat for several)",
        max_length=32)] = None,
):
    snap = _snap(request)
    conditions = []
    for w in where or []:
        col, eq, val = w.partition("=")
        if not eq or col not in snap.metadata_columns:
            have = ", ".join(snap.metadata_columns) or "none"
            raise HTTPException(400, f"where={w!r}: expected COLUMN=VALUE with a metadata column ({have})")
        conditions.append((col, val))

    def listing(rows):
        labels: dict[str, int] = {}
        for r in rows:
            labels[r["label"] or ""] = labels.get(r["label"] or "", 0) + 1
        n_ok = sum(r["status"] == "ok" for r in rows)
        return {
            "count": len(rows),
            "ok": n_ok,
            "failed": len(rows) - n_ok,
            "labels": dict(sorted(labels.items())),
            "metadata_columns": snap.metadata_columns,
            "csv_columns": snap.csv_columns,
            "takes": rows,
        }

    if status is None and label is None and not q and not conditions:
        return _send(request, snap.cached("takes", lambda: listing(snap.records)))
    rows = snap.records
    if status is not None:
        rows = [r for r in rows if r["status"] == status]
    if label is not None:
        rows = [r for r in rows if (r["label"] or "") == label]
    if q:
        needle = q.lower()
        fields = ("name", "path", "error", "label")
        rows = [
            r for r in rows
            if any(needle in str(r.get(c) or "").lower() for c in fields)
            or any(needle in str(v).lower() for v in r["metadata"].values() if v is not None)
        ]  # fmt: skip
    for col, val in conditions:
        rows = [r for r in rows if ("" if r["metadata"].get(col) is None else str(r["metadata"][col])) == val]
    return listing(rows)


@router.get("/takes/{take_id}", response_model=M.TakeDetail, responses=_ERRORS, summary="One entry in detail")
def take(request: Request, take_id: TakeId):
    snap = _snap(request)
    _known(snap, take_id)
    return S.take_detail(snap, take_id)


@router.get(
    "/takes/{take_id}/poses", response_model=M.PosesOut, responses=_ERRORS,
    summary="Joint positions of every frame (forward kinematics), int16-quantised",
)  # fmt: skip
def take_poses(request: Request, take_id: TakeId):
    state = _state(request)
    snap = state.snapshot()
    _known(snap, take_id)
    return _send(request, S.take_poses(state, snap, take_id), compress=False)


@router.get("/takes/{take_id}/energy", response_model=M.EnergyOut, responses=_ERRORS,
            summary="Energy against time (Figure 8) and its spikes")  # fmt: skip
def take_energy(
    request: Request,
    take_id: TakeId,
    variant: Annotated[str, Query(pattern="^(euler|quaternion)$")] = "euler",
    threshold: Annotated[float, Query(gt=0, le=1e6, description="robust z-score of a spike")] = 10.0,
):
    state = _state(request)
    snap = state.snapshot()
    _known(snap, take_id)
    return _send(request, S.take_energy(state, snap, take_id, variant=variant, threshold=threshold))


@router.get("/takes/{take_id}/neighbours", response_model=M.SearchResult, responses=_ERRORS,
            summary="The k nearest other entries under a feature set")  # fmt: skip
def take_neighbours(
    request: Request,
    take_id: TakeId,
    k: Annotated[int, Query(ge=1, le=200)] = 10,
    feature_set: FeatureSet = None,
    pca: Annotated[int | None, Query(ge=1, le=500, description="keep this many principal components")] = None,
):
    snap = _snap(request)
    _known(snap, take_id)
    fs = feature_set or S.default_feature_set(snap.table)
    return S.neighbours(snap, take_id, k=k, feature_set=fs, pca=pca, fallback=feature_set is None)


@router.post("/search", response_model=M.SearchResult, responses={**_ERRORS, 413: {"model": M.Problem}},
             summary="Neighbours of an uploaded BVH or AMC file (with its ASF)")  # fmt: skip
async def search_file(
    request: Request,
    file: Annotated[UploadFile, File(description="a .bvh or .amc motion")],
    asf: Annotated[UploadFile | None, File(description="the .asf skeleton of an AMC (else the CMU layout)")] = None,
    k: Annotated[int, Form(ge=1, le=200)] = 10,
    feature_set: Annotated[str | None, Form(max_length=64)] = None,
    pca: Annotated[int | None, Form(ge=1, le=500)] = None,
    fps: Annotated[float | None, Form(gt=0, le=100000, description="frame rate of an AMC (default 120)")] = None,
):
    state = _state(request)
    files = [(file.filename, await file.read())]
    if asf is not None and asf.filename:
        shown = asf.filename if asf.filename.lower().endswith(".asf") else asf.filename + ".asf"
        files.append((shown, await asf.read()))
    snap = state.snapshot()
    fs = feature_set or S.default_feature_set(snap.table)
    return await run_in_threadpool(
        S.search_upload, state, snap, files, k=k, feature_set=fs, pca=pca, fps=fps, fallback=feature_set is None
    )


@router.get("/uploads/{upload_id}/poses", response_model=M.PosesOut, responses=_ERRORS,
            summary="Joint positions of a file uploaded to /api/search (kept for a while)")  # fmt: skip
def upload_poses(request: Request, upload_id: Annotated[str, Path(pattern=UPLOAD_PATTERN.pattern)]):
    hit = _state(request).uploads.peek(upload_id)
    if hit is None:
        raise HTTPException(404, "that upload is no longer kept: search with the file again")
    return _send(request, hit["poses"], compress=False)


@router.get("/map", response_model=M.MapOut, responses=_ERRORS, summary="3-D map of a feature set")
def map_(
    request: Request,
    feature_set: Annotated[str, Query(description="feature-set name", max_length=64)] = S.MAP_FEATURE_SET,
    pca: Annotated[bool | None, Query(description="first 3 principal components (default: when not 3-D)")] = None,
    outliers: Annotated[int, Query(ge=0, le=1000, description="how many outliers to mark")] = 10,
    skeleton: Skeleton = None,
    copies: Annotated[bool, Query(description="mark each take's group of copies (fmdistance duplicates)")] = False,
):
    return S.map_points(_snap(request), feature_set=feature_set, pca=pca, n_outliers=outliers, skeleton=skeleton,
                        copies=copies)  # fmt: skip


@router.get("/duplicates", response_model=M.DuplicatesOut, responses=_ERRORS,
            summary="The copies in the library, grouped, with the kind and evidence of each pair")  # fmt: skip
def duplicates(request: Request):
    """As ``fmdistance duplicates`` finds them (default thresholds, printed in ``thresholds``): each pair's
    takes ``a`` (the longer) and ``b``, ``offset_s`` where ``b`` starts in ``a``."""
    return S.duplicate_groups(_snap(request))


@router.get("/outliers", response_model=list[M.OutlierRow], responses=_ERRORS, summary="The most unusual takes")
def outliers(
    request: Request,
    response: Response,
    n: Annotated[int, Query(ge=1, le=100000)] = 25,
    feature_set: FeatureSet = None,
    k: Annotated[int, Query(ge=1, le=100, description="the neighbour of the distance score")] = 5,
    skeleton: Skeleton = None,
):
    """Rows as ``fmdistance outliers`` scores them (the same default feature set and columns); the
    ``X-Fmdistance-Feature-Set`` header names the set, ``X-Fmdistance-Notes`` (a JSON list) says what was
    left out, e.g. how many takes have a rig that is not humanoid."""
    snap = _snap(request)
    notes: list[str] = []
    rows = S.outlier_rows(snap, feature_set=feature_set, k=k, skeleton=skeleton, notes=notes)[:n]
    used = feature_set or S.default_feature_set(S._restricted(snap, skeleton))
    response.headers["X-Fmdistance-Feature-Set"] = used
    response.headers["X-Fmdistance-Notes"] = json.dumps(notes, ensure_ascii=True)
    return rows


def _report_status(request: Request) -> dict:
    r = _state(request).report
    r.check()
    seconds = r.finished - r.started if r.finished and r.started else None
    return {
        "status": r.status,
        "error": r.error,
        "url": "/report/files/report.html" if r.folder is not None else None,
        "given": r.given is not None,
        "seconds": seconds,
    }


@router.get("/report", response_model=M.ReportStatus, summary="Whether the library's report is there")
def report_status(request: Request):
    return _report_status(request)


@router.post("/report", response_model=M.ReportStatus, status_code=202,
             summary="Build the report (sweep, figures, outliers) in the background")  # fmt: skip
def report_build(request: Request):
    _state(request).report.start()
    return _report_status(request)
