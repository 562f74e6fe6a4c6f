"""Universal Robots UR5e: not in the papers, a well-known arm for cross-checks.

Source: Universal Robots' published DH parameters for the e-Series (shared ROBOTS.md); limits as
in ros-industrial ``ur_description`` ``config/ur5e/joint_limits.yaml``: +-2 pi on every joint but
the elbow (+-pi).
"""

import numpy as np

from jaxgrasp.kinematics.chain import DHChain, dh_chain
from jaxgrasp.robots._units import deg, mm


def chain() -> DHChain:
    two_pi = 2 * np.pi
    return dh_chain(
        d=mm([162.5, 0, 0, 133.3, 99.7, 99.6]),
        a=mm([0, -425, -392.2, 0, 0, 0]),
        alpha=deg([90, 0, 0, 90, -90, 0]),
        lower=[-two_pi, -two_pi, -np.pi, -two_pi, -two_pi, -two_pi],
        upper=[two_pi, two_pi, np.pi, two_pi, two_pi, two_pi],
    )
