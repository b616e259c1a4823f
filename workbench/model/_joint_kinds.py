"""The joint kinds of ``ChainKinematics`` and its compiled kernels (a leaf both import)."""

REVOLUTE, PRISMATIC = 0, 1
