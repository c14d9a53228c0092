"""The paper in one call: download the CMU trials if needed, index, sweep, report."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..errors import FMDistanceError
from ._paper import PAPER_BEST, PAPER_ERRORS


@dataclass(frozen=True)
class ReproduceResult:
    """What :func:`reproduce` did: the data, the library, the sweep and the report."""

    data: Path
    library: Path
    report: Path
    downloaded: int
    trials: int
    labelled: int
    sweep: object  # SweepResult

    def summary(self) -> str:
        best = self.sweep.best()
        ours = self.sweep.error(PAPER_BEST)
        return (
            f"{self.labelled} labelled takes of {self.trials} trials in {self.data} "
            f"({self.downloaded} file(s) downloaded), library {self.library}\n"
            f"{PAPER_BEST}: {ours:.2f}% leave-one-out 1-NN error (paper: {PAPER_ERRORS[PAPER_BEST]:.2f}%); "
            f"best here: {best} at {self.sweep.error(best):.2f}% (paper: {PAPER_ERRORS[best]:.2f}%)\n"
            f"report: {self.report}"
        )


def _missing(data: Path, trials: list[str]) -> list[str]:
    out = []
    for t in trials:
        subject = t.split("_")[0]
        if not (data / subject / f"{t}.amc").is_file() or not (data / subject / f"{subject}.asf").is_file():
            out.append(t)
    return out


def reproduce(
    data: str | os.PathLike,
    out_dir: str | os.PathLike | None = None,
    *,
    trials: str = "paper226",
    mirror: str | None = None,
    download: bool = True,
    jobs: int | None = None,
    progress: bool | Callable = False,
) -> ReproduceResult:
    """Downloads (if needed) the paper's CMU trials into ``data``, indexes them with the paper's
    categories and CMU's frame rates, runs the 114-variant sweep and writes the report.

    Parameters
    ----------
    data : path-like
        Folder laid out as CMU's ``subjects/``: ``SS/SS.asf`` and ``SS/SS_TT.amc``.
    out_dir : path-like, optional
        Report folder (default ``data/report``).
    trials : str
        ``"paper226"`` (default), a subject or a list of trial ids (see ``trials_for``).
    mirror : str, optional
        Base URL of a server with CMU's layout (default: CMU's own).
    download : bool
        Fetch trials missing from ``data``; with ``False`` only what is there is used.
    """
    from ..datasets._download import DEFAULT_MIRROR, _index_map, _paper_map, download_cmu, trials_for
    from ..library import Library, index_library
    from ._report import build_report
    from ._sweep import sweep

    data = Path(data)
    out = Path(out_dir) if out_dir is not None else data / "report"
    wanted = trials_for(trials)
    missing = _missing(data, wanted)
    downloaded = 0
    if missing and download:
        report = download_cmu(missing, data, mirror=mirror or DEFAULT_MIRROR, progress=bool(progress))
        downloaded = report.downloaded if isinstance(report.downloaded, int) else len(report.downloaded)
        missing = _missing(data, wanted)
    present = [t for t in wanted if t not in missing]
    if not present:
        raise FMDistanceError(f"none of the {len(wanted)} trials is in {data} (download them, or check --data)")
    paper, index = _paper_map(), _index_map()
    labels = {t: paper[t]["category_name"] for t in present if t in paper}
    fps = {t: float(index[t]["fps"]) for t in present if t in index and index[t].get("fps")}
    library = data / "paper226.fmd" if trials == "paper226" else data / "library.fmd"
    roots = sorted({data / t.split("_")[0] for t in present})
    # this library is reproduce's own cache of the chosen trials: another choice may drop whole subjects
    index_library(roots, library, labels=labels, fps_table=fps, jobs=jobs, progress=progress, prune=True)
    table = Library.open(library).table()
    keep = [i for i, name in enumerate(table.meta["name"]) if name in set(present)]
    table = table.subset(keep)
    result = sweep(table)
    html = build_report(table, out, sweep_result=result, title="FMDistance on the paper's CMU trials")
    labelled = int(table.meta["label"].notna().sum())
    return ReproduceResult(data, library, html, downloaded, len(present), labelled, result)
