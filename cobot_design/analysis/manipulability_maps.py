r"""Manipulability maps over the workspace and joint space, and profiles along paths.

The measures of :mod:`cobot_design.analysis.manipulability` (Yoshikawa the paper, inverse
condition number, minimum singular value, Yoshikawa's dynamic manipulability [2]_),
evaluated for many configurations at once: the parametric CasADi Function's
instructions replayed by numpy over whole arrays (``_evaluate`` in that module; no
``Function.map`` is built and no ``DM`` converted per call):

- :func:`workspace_map`: an x-y grid of end-effector positions through the closed-form
  inverse kinematics of :mod:`cobot_design.paths.ik` (one elbow branch; unreachable
  points masked), with the symbolic singular loci; for a three-link chain, at the best
  posture of each point's self-motion;
- :func:`joint_space_map`: a grid of two joint angles;
- :func:`path_profile`: along a path (a paper preset of Eqs. (11), (12) of [3]_, any
  object with ``X_d(t)``, or points), through the inverse kinematics;
- :func:`trajectory_profile`: along joint angles (e.g. a simulation's), any N.

Results are frozen dataclasses of numpy arrays and metadata, saved as ``.npz`` + ``.json``
(atomically) and loaded back; plotting (:mod:`cobot_design.analysis.manipulability_plots`)
takes them and never recomputes.

References
----------
.. [1] T. Yoshikawa, "Manipulability of robotic mechanisms", The International Journal
   of Robotics Research 4(2), 3-9, 1985.
.. [2] T. Yoshikawa, "Dynamic manipulability of robot manipulators", Journal of Robotic
   Systems 2(1), 113-124, 1985.
.. [3] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from .manipulability_profiles import (
    ManipulabilityProfile,
    ProfileMinimum,
    path_profile,
    trajectory_profile,
)
from .workspace_maps import JointSpaceMap, WorkspaceMap, joint_space_map, workspace_map

__all__ = [
    "WorkspaceMap",
    "workspace_map",
    "JointSpaceMap",
    "joint_space_map",
    "ProfileMinimum",
    "ManipulabilityProfile",
    "path_profile",
    "trajectory_profile",
]
