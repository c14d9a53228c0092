"""The rig layer: what each joint of any skeleton is, in terms of a human body.

Between the motion model and the features: readers know nothing of it, and the body map and
``est`` weights of :mod:`fmdistance.features` read from it.

* :func:`map_rig` - each joint's canonical (CMU) joint, by name across the usual conventions and,
  where names do not say, by the shape of the tree; whether the rig is humanoid, and why.
* :func:`rest_pose` - the rest pose with bones a converter lost put back (format-independent lengths).
* :func:`body_height` - the body's standing height from the rest pose: the unit-free length of root motion.
* :func:`read_mapping_file` - the user's mapping file (``--body-map``).
* :func:`root_chain` - the chain from the top node down to the body's root (whose world position
  gives root energies), and :func:`lateral_axis` - the body's right-to-left axis (for its heading).
* :data:`CMU_JOINTS`, :data:`CMU_ROTATING_JOINTS`, :data:`CORE_GROUPS`, :data:`STANDARD_LENGTHS`.

>>> from fmdistance.rig import map_rig
>>> from fmdistance.motion import Joint, Skeleton
>>> names = ["mixamorig:Hips", "mixamorig:LeftUpLeg", "mixamorig:LeftLeg"]
>>> skel = Skeleton(tuple(Joint(n, p, (0.0, -1.0, 0.0)) for n, p in zip(names, [None, 0, 1])), ())
>>> [m.canonical for m in map_rig(skel).joints]
['root', 'lfemur', 'ltibia']
"""

from ._canonical import CMU_JOINTS, CMU_ROTATING_JOINTS, CORE_GROUPS, STANDARD_LENGTHS, canonical_class
from ._heading import Lateral, lateral_axis, side_of
from ._lengths import ZERO_BONE, RestPose, body_height, rest_pose
from ._map import MAX_LEG_SPINE_ANGLE, MIN_BODY_ANGLE, MIN_CORE_SHARE, JointMapping, JointOverride, RigMap, map_rig
from ._mapfile import MappingFileError, MappingRow, mapping_row, overrides_of, read_mapping_file
from ._names import parse_name, tree_order
from ._root import DOMINANT, RootChain, root_chain
from ._topology import TopologyMap, map_by_topology

__all__ = [
    "map_rig",
    "RigMap",
    "JointMapping",
    "JointOverride",
    "read_mapping_file",
    "mapping_row",
    "overrides_of",
    "MappingRow",
    "MappingFileError",
    "rest_pose",
    "RestPose",
    "body_height",
    "map_by_topology",
    "TopologyMap",
    "parse_name",
    "tree_order",
    "canonical_class",
    "CMU_JOINTS",
    "CMU_ROTATING_JOINTS",
    "CORE_GROUPS",
    "STANDARD_LENGTHS",
    "MIN_CORE_SHARE",
    "MAX_LEG_SPINE_ANGLE",
    "MIN_BODY_ANGLE",
    "ZERO_BONE",
    "DOMINANT",
    "Lateral",
    "RootChain",
    "lateral_axis",
    "root_chain",
    "side_of",
]
