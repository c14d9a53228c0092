"""What a rig is made of, whatever its source: the body's root and its lateral axis."""

from ._heading import Lateral, lateral_axis, side_of
from ._root import DOMINANT, RootChain, root_chain

__all__ = ["DOMINANT", "Lateral", "RootChain", "lateral_axis", "root_chain", "side_of"]
