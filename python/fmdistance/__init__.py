"""fmdistance: fast, length-independent similarity of motion-capture takes.

Implements FMDistance (Onuma, Faloutsos, Hodgins, CMU-CS-07-164): each take is
reduced to the mean kinetic energy of its channels, and takes are compared by
the Euclidean distance of those vectors.

>>> import fmdistance
>>> sorted(n for n in fmdistance.__all__ if not n[0].isupper())
['profile', 'read']
"""

from .errors import FMDistanceError, FMDistanceWarning, MotionFileError, ParseError, TooFewFramesError
from .io import read
from .motion import Channel, Joint, Motion, Skeleton
from .profile import EnergyProfile, profile

__version__ = "0.1.0"

__all__ = [
    "read",
    "profile",
    "Motion",
    "Skeleton",
    "Joint",
    "Channel",
    "EnergyProfile",
    "FMDistanceError",
    "FMDistanceWarning",
    "MotionFileError",
    "ParseError",
    "TooFewFramesError",
]
