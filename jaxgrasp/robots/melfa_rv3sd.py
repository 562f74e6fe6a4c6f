"""Mitsubishi MELFA RV-3SD (paper A).

Source: PetraMicanovic/mecanum-manipulator-ros2 URDF (ported from melfa_description rv3sdb),
cross-checked with the RoboDK-style table of the PyPI package robotkinematicscatalogue, as checked
in shared ROBOTS.md. Frame 6 is the flange. Limits are the URDF's; another source gives
J3 -90..137 deg, we use the URDF's -20..171 deg.
"""

from jaxgrasp.kinematics.chain import DHChain, dh_chain
from jaxgrasp.robots._units import deg, mm


def chain() -> DHChain:
    return dh_chain(
        d=mm([350, 0, 0, 270, 0, 85]),
        a=mm([95, 245, 135, 0, 0, 0]),
        alpha=deg([-90, 0, -90, 90, -90, 0]),
        offset=deg([0, -90, -90, 0, 0, 0]),
        lower=deg([-170, -90, -20, -160, -120, -360]),
        upper=deg([170, 135, 171, 160, 120, 360]),
    )
