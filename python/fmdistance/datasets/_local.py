"""CMU trials in a local folder: which of the requested ones are there, which were fetched, which are
missing and why (:func:`prepare_cmu`).

The folder has CMU's layout, ``SS/SS.asf`` and ``SS/SS_TT.amc``. A trial is usable when its AMC is
there; without its subject's ASF it is read with the standard CMU 31-bone layout, as
:func:`~fmdistance.library.index_library` reads it, and the trial's ``asf`` says so.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import FMDistanceError
from ..io.amc import find_asf
from ._download import DEFAULT_MIRROR, DownloadReport, MirrorUnreachable, _index_map, _paper_map, download_cmu
from ._download import trials_for as _trials_for

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["CmuTrials", "prepare_cmu", "TRIAL_STATUSES", "NO_ASF"]

#: What ``CmuTrials.trials["status"]`` can say, and whether such a trial can be used.
TRIAL_STATUSES = {
    "found": True,  # its AMC was in the folder already
    "downloaded": True,  # fetched in this run
    "not on the server": False,  # the mirror answered 404 (or refused it)
    "download failed": False,  # the transfer did not complete (reason says why)
    "not downloaded": False,  # not in the folder, and downloading was not asked for or not possible
}
#: The ``asf`` of a trial whose subject's ASF is absent.
NO_ASF = "absent: read with the standard CMU 31-bone layout"


@dataclass(frozen=True)
class CmuTrials:
    """The requested CMU trials in a folder, one row each (:func:`prepare_cmu`).

    Attributes
    ----------
    dest : Path
    trials : DataFrame
        ``trial``, ``subject``, ``category_code`` and ``category_name`` (the paper's, empty for trials
        not among its 226), ``fps`` (CMU's index), ``amc`` (path or None), ``asf`` (path, or
        :data:`NO_ASF`), ``status`` (:data:`TRIAL_STATUSES`), ``reason`` (why a trial is missing).
    download : DownloadReport or None
        The download run, when there was one.
    """

    dest: Path
    trials: pd.DataFrame
    download: DownloadReport | None = None

    @property
    def usable(self) -> pd.DataFrame:
        """The trials whose AMC is in the folder."""
        return self.trials[self.trials["status"].map(TRIAL_STATUSES)].reset_index(drop=True)

    @property
    def missing(self) -> pd.DataFrame:
        """The trials that are not, with ``status`` and ``reason``."""
        return self.trials[~self.trials["status"].map(TRIAL_STATUSES)].reset_index(drop=True)

    def labels(self) -> dict[str, str]:
        """trial -> the paper's category name, for the usable trials among the paper's 226."""
        u = self.usable
        return {t: c for t, c in zip(u["trial"], u["category_name"], strict=True) if c}

    def frame_rates(self) -> dict[str, float]:
        """trial -> CMU's frame rate, for the usable trials CMU's index lists."""
        u = self.usable
        return {t: float(f) for t, f in zip(u["trial"], u["fps"], strict=True) if f == f and f}


def _local(dest: Path, trial: str) -> tuple[Path | None, Path | None]:
    subject = trial.split("_")[0]
    amc = dest / subject / f"{trial}.amc"
    if not amc.is_file():
        return None, None
    return amc, find_asf(amc)


def _why(reason: str) -> str:
    return "not on the server" if "not on the server" in reason or "HTTP 4" in reason else "download failed"


def prepare_cmu(
    trials: str | os.PathLike | Iterable[str],
    dest: str | os.PathLike,
    *,
    download: bool = True,
    mirror: str | None = None,
    progress: bool = False,
    retries: int = 3,
    timeout: float = 30,
) -> CmuTrials:
    """The requested CMU trials in ``dest``, fetching those whose AMC is not there (with ``download``).

    Only what is missing is fetched: the AMC of an absent trial, and its subject's ASF when that is
    absent too. A trial whose AMC is there but whose subject's ASF is not is usable (read with the
    standard layout); its ``asf`` column says so. A mirror that cannot be reached leaves the missing
    trials ``"not downloaded"`` with the reason, when some trials are there; when none is, it raises.

    Parameters
    ----------
    trials : str, path-like or iterable of str
        As for :func:`~fmdistance.datasets.trials_for` (``"paper226"``, a subject, trial ids, a file).
    dest : path-like
        Folder with CMU's layout (created when something is downloaded into it).
    download : bool
        Fetch the missing trials from ``mirror``.
    mirror : str, optional
        Base URL with CMU's layout (default :data:`~fmdistance.datasets.DEFAULT_MIRROR`).
    progress : bool
        A progress bar on standard error while downloading.
    retries, timeout
        As for :func:`~fmdistance.datasets.download_cmu`.

    Returns
    -------
    CmuTrials

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from fmdistance.datasets.synthetic import write_demo_take
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = write_demo_take(d / "07" / "07_01.amc", "walk", seed=1)
    >>> c = prepare_cmu("07_01,07_02", d, download=False)
    >>> c.trials[["trial", "category_name", "status"]].values.tolist()
    [['07_01', 'Walking', 'found'], ['07_02', 'Walking', 'not downloaded']]
    >>> c.labels(), c.frame_rates()
    ({'07_01': 'Walking'}, {'07_01': 120.0})
    """
    import pandas as pd  # lazy: loads pandas, pyarrow

    dest = Path(dest).expanduser()
    wanted = _trials_for(trials) if isinstance(trials, str | os.PathLike) else _trials_for(list(trials))
    present = {t: _local(dest, t) for t in wanted}
    absent = [t for t in wanted if present[t][0] is None]
    reasons: dict[str, tuple[str, str]] = {}
    fetched: set[str] = set()
    report = None
    if absent and download:
        base = mirror or DEFAULT_MIRROR
        try:
            report = download_cmu(absent, dest, mirror=base, progress=progress, retries=retries, timeout=timeout)
        except MirrorUnreachable as e:
            if len(absent) == len(wanted):
                raise
            reasons = {t: ("not downloaded", str(e)) for t in absent}
        else:
            failed = dict(report.failed)
            for t in absent:
                rel = f"{t.split('_')[0]}/{t}.amc"
                if rel in failed:
                    reasons[t] = (_why(failed[rel]), failed[rel])
                elif rel in report.downloaded or rel in report.skipped:
                    fetched.add(t)
            present = {t: _local(dest, t) for t in wanted}
    elif absent:
        for t in absent:
            reasons[t] = ("not downloaded", f"not in {dest} (downloading was not asked for)")
    index, paper = _index_map(), _paper_map()
    rows = []
    for t in wanted:
        amc, asf = present[t]
        if amc is not None:
            status, reason = ("downloaded" if t in fetched else "found"), ""
        else:
            status, reason = reasons.get(t, ("download failed", "the file is not there after the download"))
        p, i = paper.get(t, {}), index.get(t, {})
        rows.append(
            {
                "trial": t,
                "subject": t.split("_")[0],
                "category_code": p.get("category_code", ""),
                "category_name": p.get("category_name", ""),
                "fps": float(i["fps"]) if i.get("fps") else float("nan"),
                "amc": str(amc) if amc is not None else None,
                "asf": (str(asf) if asf is not None else NO_ASF) if amc is not None else None,
                "status": status,
                "reason": reason,
            }
        )
    if not rows:  # pragma: no cover - trials_for never returns an empty list
        raise FMDistanceError("no trials requested")
    return CmuTrials(dest, pd.DataFrame(rows), report)
