"""What a rig is made of, whatever its source: the body's root (and, in time, the joint map and bone lengths)."""

from ._root import DOMINANT, RootChain, root_chain

__all__ = ["DOMINANT", "RootChain", "root_chain"]
