"""The Label page's API: suggestions for the unlabelled takes (``fmdistance label``), saving accepted labels.

Labels come from the CSV given to ``serve --labels`` (else the library's own, read-only). A save
writes that CSV with :func:`fmdistance.labeling.save_labels` (locked, atomic, a backup of the old file).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import numpy as np
from fastapi import APIRouter, Body, HTTPException, Query, Request, Response
from fastapi.concurrency import run_in_threadpool

from .._output import json_records
from ..errors import FMDistanceError
from ._state import ID_PATTERN

router = APIRouter(prefix="/api/label")


def _csv(request: Request) -> Path | None:
    return getattr(request.app.state, "labels_csv", None)


def _stamp(path: Path | None) -> tuple:
    if path is None:
        return ()
    try:
        st = os.stat(path)
    except OSError:
        return ("missing",)
    return (st.st_mtime_ns, st.st_size)


def _result(request: Request, feature_set: str | None, threshold: float, group_column: str | None):
    """(snapshot, table, LabelResult), cached per library version, labels file version and options."""
    from ..labeling import DEFAULT_THRESHOLD, suggest_labels  # lazy: loads scipy, sklearn, rich
    from ..labeling._labels_file import apply_labels  # lazy: loads scipy, sklearn, rich

    snap = request.app.state.fmd.snapshot()
    path = _csv(request)
    from ..features import default_feature_set  # lazy: 13 more modules at import

    fs = feature_set or default_feature_set(snap.table)  # 31-LOG-cons-qua-norm across several rigs
    th = DEFAULT_THRESHOLD if threshold is None else threshold

    def make():
        table = snap.table
        if path is not None:
            table = apply_labels(table, path)
        return table, suggest_labels(table, feature_set=fs, threshold=th, group_column=group_column or None)

    table, res = snap.analyses.get(("label", fs, th, group_column, str(path), _stamp(path)), make)
    return snap, table, res


@router.get("", summary="Suggested labels for the unlabelled takes, most confident first")
def suggestions(
    request: Request,
    feature_set: Annotated[str | None, Query(max_length=64)] = None,
    threshold: Annotated[float | None, Query(ge=0, le=1)] = None,
    group_column: Annotated[str | None, Query(max_length=64)] = None,
):
    """As ``fmdistance label`` gives them: per take its ``suggestion`` (``unknown`` below the threshold),
    ``confidence``, ``runner_up`` and ``support`` (nearest labelled takes, by id), and the calibration's
    ``ece`` and ``coverage`` table; ``labels_file`` says whether saving is possible."""

    _, table, res = _result(request, feature_set, threshold, group_column)
    ids = table.meta["id"].astype(str).to_numpy()
    names = table.meta["name"].astype(str).to_numpy()
    lab_ids = ids[res.classifier.fit_index_]
    by_name = {n: i for n, i in zip(names[res.classifier.fit_index_], lab_ids, strict=True)}
    rows = []
    for pos, r in zip(res.positions, res.suggestions.itertuples(index=False), strict=True):
        sup = [s for s in r.support.split(";") if s]
        dist = [float(d) for d in r.support_distance.split(";") if d]
        rows.append({"id": ids[pos], "name": r.name, "suggestion": r.suggestion, "confidence": r.confidence,
                     "best": r.best, "runner_up": r.runner_up, "runner_up_confidence": r.runner_up_confidence,
                     "support": [{"id": by_name.get(s), "name": s, "distance": d}
                                 for s, d in zip(sup, dist, strict=False)]})  # fmt: skip
    clf = res.classifier
    return {
        "threshold": res.threshold,
        "ece": None if not np.isfinite(res.ece) else res.ece,
        "protocol": res.protocol,
        "classes": [str(c) for c in clf.classes_],
        "n_labelled": int(len(clf.y_fit_)),
        "coverage": json_records(res.coverage()),
        "labels_file": _csv(request) is not None,
        "rows": rows,
    }


@router.get("/reliability.png", summary="The reliability diagram of the calibration (PNG)")
def reliability(
    request: Request,
    feature_set: Annotated[str | None, Query(max_length=64)] = None,
    threshold: Annotated[float | None, Query(ge=0, le=1)] = None,
    group_column: Annotated[str | None, Query(max_length=64)] = None,
):
    from ..labeling._figure import reliability_png  # lazy: loads scipy, sklearn, rich

    _, _, res = _result(request, feature_set, threshold, group_column)
    png = reliability_png(res.classifier.oof_confidence_, res.classifier.oof_right_)
    return Response(png, media_type="image/png", headers={"Cache-Control": "no-store"})


@router.post("/save", summary="Save accepted or corrected labels into the labels file")
async def save(request: Request, labels: Annotated[dict[str, str], Body(embed=True, max_length=10000)]):
    """``{"labels": {take id: label}}``: each take's label is written into the ``serve --labels`` CSV under
    its name (locked, atomic, the old file kept as ``NAME.bak``); two saves at once both land."""
    from ..labeling._labels_file import save_labels  # lazy: loads scipy, sklearn, rich

    path = _csv(request)
    if path is None:
        raise HTTPException(409, "no labels file: start serve with --labels CSV to save labels")
    snap = request.app.state.fmd.snapshot()
    named = {}
    for take_id, label in labels.items():
        if not ID_PATTERN.match(take_id) or take_id not in snap.row_of:
            raise HTTPException(404, f"no take {take_id[:40]!r}")
        named[str(snap.entries["name"].iloc[snap.row_of[take_id]])] = label
    try:
        counts = await run_in_threadpool(save_labels, path, named)
    except FMDistanceError as e:
        raise HTTPException(400, str(e)) from None
    return {"saved": len(named), **counts, "file": path.name}
