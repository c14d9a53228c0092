"""fmdistance: fast, length-independent similarity of motion-capture takes.

Implements FMDistance (Onuma, Faloutsos, Hodgins, CMU-CS-07-164): each take is
reduced to the mean kinetic energy of its channels, and takes are compared by
the Euclidean distance of those vectors.

The layers, lowest first: :mod:`fmdistance.io` (readers), :class:`Motion`,
:mod:`fmdistance.rig` (joint maps of any rig), :func:`profile` (energy profiles),
:mod:`fmdistance.library` (a Parquet index of a folder of takes),
:mod:`fmdistance.features` (the paper's feature sets), :mod:`fmdistance.search` and
:mod:`fmdistance.evaluation`.

>>> import fmdistance
>>> sorted(n for n in fmdistance.__all__ if not n[0].isupper())
['index_library', 'leave_one_out', 'open_library', 'profile', 'read']
>>> {"MotionSearch", "index_library", "open_library"} <= set(dir(fmdistance))
True
"""

from ._version import __version__  # noqa: F401 (fmdistance.__version__)
from .errors import FMDistanceError, FMDistanceWarning, MotionFileError, ParseError, TooFewFramesError
from .profile import EnergyProfile, profile  # eager: the function, not the submodule, is fmdistance.profile

# everything loads on first use, so that a command (``fmdistance search``) imports only what it needs
_LAZY = {
    "read": ("fmdistance.io", "read"),
    "Motion": ("fmdistance.motion", "Motion"),
    "Skeleton": ("fmdistance.motion", "Skeleton"),
    "Joint": ("fmdistance.motion", "Joint"),
    "Channel": ("fmdistance.motion", "Channel"),
    "Note": ("fmdistance.motion", "Note"),
    "Library": ("fmdistance.library", "Library"),
    "index_library": ("fmdistance.library", "index_library"),
    "ProfileTable": ("fmdistance.table", "ProfileTable"),
    "MotionSearch": ("fmdistance.search", "MotionSearch"),
    "leave_one_out": ("fmdistance.evaluation", "leave_one_out"),
    "FMDistance": ("fmdistance.features", "FMDistance"),
}


def open_library(path):
    """Opens a library file made by ``fmdistance index`` (see :class:`fmdistance.library.Library`)."""
    from .library import Library  # lazy: loads pyarrow

    return Library.open(path)


def __getattr__(name: str):
    # pandas, pyarrow and scikit-learn load only when these are used
    if name in _LAZY:
        import importlib  # lazy: here, not a name of the package (dir(fmdistance) lists its globals)

        module, attr = _LAZY[name]
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'fmdistance' has no attribute {name!r}")


def __dir__() -> list[str]:
    # the lazily loaded names are public too
    return sorted(set(globals()) | set(__all__))


__all__ = [
    "read",
    "profile",
    "open_library",
    "index_library",
    "leave_one_out",
    "Library",
    "ProfileTable",
    "MotionSearch",
    "FMDistance",
    "Motion",
    "Skeleton",
    "Joint",
    "Channel",
    "Note",
    "EnergyProfile",
    "FMDistanceError",
    "FMDistanceWarning",
    "MotionFileError",
    "ParseError",
    "TooFewFramesError",
]
