"""The paper in one call: download the CMU trials if needed, index, sweep, report, and say what of the
paper's data it had."""

from __future__ import annotations

import functools
import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from .._output import short_path
from .._progress import StageProgress
from ..errors import FMDistanceError
from ._paper import PAPER_BEST, PAPER_CLASSES, PAPER_ERRORS, PAPER_N, paper_caveat
from ._report import ReportPart, build_report
from ._sweep import sweep

__all__ = ["reproduce", "ReproduceResult", "MISSING_CSV", "locate_cmu_data", "default_outputs"]

#: The list of the requested trials that were not used, written beside the report.
MISSING_CSV = "missing_trials.csv"
#: ``ReproduceResult.trials["status"]`` of a trial whose file is there but could not be read.
UNREADABLE = "unreadable"


@dataclass(frozen=True)
class ReproduceResult:
    """What :func:`reproduce` did: the data it found, the library, the sweep and the report.

    Attributes
    ----------
    data, library, report : Path
        The data folder, the library file and ``report.html``.
    trials : DataFrame
        One row per requested trial: ``trial``, ``category_code``, ``category_name`` (the paper's),
        ``status`` (``found``, ``downloaded``, ``not on the server``, ``download failed``,
        ``not downloaded`` or ``unreadable``), ``reason``, ``asf`` and ``used``.
    downloaded : int
        Files downloaded in this run.
    sweep : SweepResult
    missing_csv : Path
        :data:`MISSING_CSV` beside the report: the requested trials not used, with status and reason.
    """

    data: Path
    library: Path
    report: Path
    trials: pd.DataFrame
    downloaded: int
    sweep: object  # SweepResult
    missing_csv: Path

    @property
    def requested(self) -> int:
        return len(self.trials)

    @property
    def used(self) -> int:
        """Trials indexed and used."""
        return int(self.trials["used"].sum())

    @property
    def labelled(self) -> int:
        """Labelled takes the sweep evaluated."""
        return self.sweep.n

    @property
    def missing(self) -> pd.DataFrame:
        """The requested trials that were not used, with ``status`` and ``reason``."""
        return self.trials[~self.trials["used"]].reset_index(drop=True)

    @property
    def complete(self) -> bool:
        """Whether every requested trial was used."""
        return bool(self.trials["used"].all())

    @property
    def caveat(self) -> str | None:
        """What every comparison with the paper must say when the data are not the paper's (or None)."""
        return paper_caveat(self.sweep.n, len(self.sweep.classes))

    def counts(self) -> dict[str, int]:
        """Requested trials by status, in a fixed order (statuses with no trial left out)."""
        order = ["found", "downloaded", "not on the server", "download failed", "not downloaded", UNREADABLE]
        c = self.trials["status"].value_counts()
        return {s: int(c[s]) for s in order if s in c}

    def classes(self) -> pd.DataFrame:
        """Per paper class: ``code``, ``class``, ``paper`` (the paper's takes), ``requested``, ``used``."""
        t = self.trials
        rows = []
        for code, (name, n) in _paper_classes().items():
            mine = t[t["category_code"] == code]
            rows.append({"code": code, "class": name, "paper": n, "requested": len(mine),
                         "used": int(mine["used"].sum())})  # fmt: skip
        return pd.DataFrame(rows)

    def data_lines(self, *, missing_csv: str | None = None) -> list[str]:
        """What of the paper's data this run had: counts by status, classes, trials without ASF, and
        where the missing ones are listed (``missing_csv``, default: the CSV's path)."""
        cls = self.classes()
        n_cls = int((cls["used"] > 0).sum())
        counts = ", ".join(f"{s} {n}" for s, n in self.counts().items())
        lines = [
            f"{self.used} of the {self.requested} requested trials used ({counts}); the paper has {PAPER_N} "
            f"trials of {len(PAPER_CLASSES)} classes, {n_cls} of them here."
        ]
        no_asf = self.trials[self.trials["used"] & self.trials["asf"].astype(str).str.startswith("absent")]
        if len(no_asf):
            subjects = ", ".join(sorted(set(no_asf["trial"].str.split("_").str[0])))
            lines.append(
                f"{len(no_asf)} trial(s) read without their subject's ASF (subject {subjects}): the standard CMU "
                "31-bone layout was assumed."
            )
        if len(self.missing):
            reasons = self.missing.groupby("status", sort=False)["trial"].count()
            what = "; ".join(f"{s}: {n}" for s, n in reasons.items())
            where = missing_csv if missing_csv is not None else short_path(self.missing_csv)
            lines.append(f"missing {len(self.missing)} ({what}), listed in {where}")
        return lines

    def summary(self) -> str:
        best = self.sweep.best()
        ours = self.sweep.error(PAPER_BEST)
        caveat = f"; {self.caveat}" if self.caveat else ""
        lines = self.data_lines()
        lines.append(f"{self.labelled} labelled takes of {len(self.sweep.classes)} classes, library {self.library}")
        lines.append(
            f"{PAPER_BEST}: {ours:.2f}% leave-one-out 1-NN error (paper: {PAPER_ERRORS[PAPER_BEST]:.2f}%{caveat})"
        )
        lines.append(
            f"best here: {best} at {self.sweep.error(best):.2f}% (paper: {PAPER_ERRORS[best]:.2f}%{caveat})"
        )
        lines.append(f"report: {self.report}")
        return "\n".join(lines)


_SUBJECT = re.compile(r"^\d{1,3}$")


def _subject_folders(folder: Path) -> int:
    """How many CMU subject folders (``SS`` holding an ``SS_TT.amc``) ``folder`` holds."""
    n = 0
    try:
        subs = [e for e in os.scandir(folder) if e.is_dir() and _SUBJECT.match(e.name)]
    except OSError:
        return 0
    for sub in subs:
        try:
            if any(f.name.lower().startswith(sub.name + "_") and f.name.lower().endswith(".amc")
                   for f in os.scandir(sub.path)):  # fmt: skip
                n += 1
        except OSError:
            continue
    return n


def locate_cmu_data(data: str | os.PathLike, *, depth: int = 3) -> Path:
    """The folder at or below ``data`` (up to ``depth`` levels) that holds CMU's subject folders
    (``SS/SS_TT.amc``): ``data`` itself when it does, or when no folder below does (a download then
    goes into it); else the one below with the most subject folders (the shallowest on a tie), such
    as ``data/asfamc`` of a download laid out ``cmu/asfamc/SS/...``.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "asfamc" / "07").mkdir(parents=True), (d / "asfamc" / "07" / "07_01.amc").write_text("")
    >>> locate_cmu_data(d) == d / "asfamc", locate_cmu_data(d / "asfamc") == d / "asfamc"
    (True, True)
    """
    data = Path(data).expanduser()
    if not data.is_dir() or _subject_folders(data):
        return data
    best: tuple[int, int, str] | None = None
    level = [data]
    for d in range(1, depth + 1):
        below = []
        for folder in level:
            try:
                subs = [e for e in os.scandir(folder) if e.is_dir() and not e.name.startswith(".")]
            except OSError:
                continue
            below += sorted(Path(e.path) for e in subs if not _SUBJECT.match(e.name))
        for folder in below:
            n = _subject_folders(folder)
            if n and (best is None or (-n, d) < (best[0], best[1])):
                best = (-n, d, str(folder))
        level = below
    return Path(best[2]) if best is not None else data


def default_outputs(trials: str = "paper226") -> tuple[Path, Path]:
    """Where :func:`reproduce` writes by default: ``report/`` and the library (``paper226.fmd``, or
    ``library.fmd`` for other trials) in the working directory, never inside the (often shared or
    read-only) data folder."""
    cwd = Path.cwd()
    return cwd / "report", cwd / ("paper226.fmd" if trials == "paper226" else "library.fmd")


@functools.cache
def _paper_classes() -> dict[str, tuple[str, int]]:
    """code -> (name, takes) of the paper's 12 classes, from the shipped list of its 226 trials."""
    from ..datasets import paper226  # lazy: loads email, http, urllib

    t = paper226()
    return {str(c): (str(g["category_name"].iloc[0]), len(g)) for c, g in t.groupby("category_code", sort=True)}


def _data_part(result: ReproduceResult):
    """The report's first section: what of the paper's data was found, by class, and what is missing."""
    part = ReportPart()
    sec = part.section("The data: what of the paper's trials was found")
    if result.caveat:
        sec.text(f"Every comparison with the paper's numbers below is {result.caveat}.")
    sec.table(result.classes(), caption="takes per class: the paper's, requested, used")
    missing = result.missing[["trial", "category_code", "category_name", "status", "reason"]]
    if len(missing):
        sec.table(missing.head(20), caption=f"missing trials ({len(missing)}; all in {MISSING_CSV})")
    return part


def reproduce(
    data: str | os.PathLike,
    out_dir: str | os.PathLike | None = None,
    *,
    trials: str = "paper226",
    mirror: str | None = None,
    download: bool = True,
    library: str | os.PathLike | None = None,
    jobs: int | None = None,
    progress: bool | Callable = False,
) -> ReproduceResult:
    """Downloads (if needed) the paper's CMU trials into ``data``, indexes them with the paper's
    categories and CMU's frame rates, runs the 114-variant sweep and writes the report.

    The result and the report say how many of the requested trials were found, downloaded, missing
    on the server or unreadable (each with its reason), per class against the paper's, and every
    comparison with the paper's numbers says when the data differ from the paper's 226 takes of 12
    classes. The missing trials go to :data:`MISSING_CSV` beside the report.

    Parameters
    ----------
    data : path-like
        Folder laid out as CMU's ``subjects/``: ``SS/SS.asf`` and ``SS/SS_TT.amc``, or a folder that holds
        such a folder up to three levels down (``cmu/`` of ``cmu/asfamc/SS/...``:
        :func:`locate_cmu_data`; ``ReproduceResult.data`` is the folder used). A trial whose
        subject's ASF is absent is read with the standard CMU layout (as ``index`` does).
    out_dir : path-like, optional
        Report folder (default ``report`` in the working directory: :func:`default_outputs`).
    trials : str
        ``"paper226"`` (default), a subject or a list of trial ids (see ``trials_for``).
    mirror : str, optional
        Base URL of a server with CMU's layout (default: CMU's own).
    download : bool
        Fetch trials missing from ``data``; with ``False`` only what is there is used.
    library : path-like, optional
        The library file (default ``paper226.fmd`` in the working directory, or ``library.fmd`` for other
        trials).
    jobs : int, optional
        Files read at once.
    progress : bool or callable
        ``True``: progress bars on standard error (download, indexing, sweep, report).
    """
    from ..datasets import prepare_cmu  # lazy: loads email, http, urllib
    from ..library import Library, index_library  # lazy: loads pyarrow

    data = locate_cmu_data(data)
    default_out, default_library = default_outputs(trials)
    out = Path(out_dir) if out_dir is not None else default_out
    local = prepare_cmu(trials, data, download=download, mirror=mirror, progress=bool(progress))
    usable = local.usable
    if not len(usable):
        why = "; ".join(f"{s}: {n}" for s, n in local.trials["status"].value_counts().items())
        raise FMDistanceError(
            f"none of the {len(local.trials)} trials is in {data} ({why}), nor in a folder up to 3 levels "
            "below it; download them, or give --data the folder that holds the subject folders (SS/SS_TT.amc)"
        )
    library = Path(library) if library is not None else default_library
    roots = sorted({data / t.split("_")[0] for t in usable["trial"]})
    # this library is reproduce's own cache of the chosen trials: another choice may drop whole subjects;
    # profiled with the paper's 5-frame filter, as its tables were
    index_library(roots, library, labels=local.labels(), fps_table=local.frame_rates(), jobs=jobs,
                  progress=progress, prune=True, time_base="paper")  # fmt: skip
    lib = Library.open(library)
    entries = lib.entries
    wanted = set(usable["trial"])
    ok = entries[(entries["status"] == "ok") & entries["name"].isin(wanted)]
    bad = entries[(entries["status"] != "ok") & entries["name"].isin(wanted)]
    table = lib.table()
    table = table.subset([i for i, name in enumerate(table.meta["name"]) if name in set(ok["name"])])

    status = local.trials.copy()
    errors = dict(zip(bad["name"], bad["error"].astype(str), strict=True))
    for i, t in enumerate(status["trial"]):
        if t in errors:
            status.loc[i, ["status", "reason"]] = [UNREADABLE, errors[t]]
    status["used"] = status["trial"].isin(set(ok["name"]))
    status = status[["trial", "category_code", "category_name", "status", "reason", "asf", "used"]]
    if table.n_labelled < 2:
        raise FMDistanceError(
            f"only {table.n_labelled} labelled take(s) of the {len(status)} trials could be used; the sweep needs 2"
        )
    with StageProgress(enabled=progress is True) as say:
        result = sweep(table, progress=lambda d, t, _n: say("leave-one-out 1-NN of every feature set", d, t))
        draft = ReproduceResult(data, library, out / "report.html", status, _downloaded(local), result,
                                out / MISSING_CSV)  # fmt: skip
        part = _data_part(draft)
        missing = draft.missing[["trial", "category_code", "category_name", "status", "reason"]]
        part.files[MISSING_CSV] = missing.to_csv(index=False)
        html = build_report(table, out, sweep_result=result, title="FMDistance on the paper's CMU trials",
                            preface=[part], lead=draft.data_lines(missing_csv=MISSING_CSV), progress=say)  # fmt: skip
    return ReproduceResult(data, library, html, status, _downloaded(local), result, out / MISSING_CSV)


def _downloaded(local) -> int:
    return len(local.download.downloaded) if local.download is not None else 0
