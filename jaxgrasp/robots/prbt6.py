"""Pilz PRBT 6 (paper C).

Source: PilzDE/pilz_robots ``prbt_support/urdf/prbt_macro.xacro`` as checked in shared ROBOTS.md;
frame 6 is the URDF ``flange``; reach 350 + 307 + 84 = 741 mm. Velocity limit 1.57 rad/s and
acceleration limit 3.49 rad/s^2 on every joint.
"""

from jaxgrasp.kinematics.chain import DHChain, dh_chain
from jaxgrasp.robots._units import deg, mm

VELOCITY_LIMIT_RAD_S = 1.57
ACCELERATION_LIMIT_RAD_S2 = 3.49


def chain() -> DHChain:
    return dh_chain(
        d=mm([260.4, 0, 0, 307, 0, 84]),
        a=mm([0, 350, 0, 0, 0, 0]),
        alpha=deg([-90, 180, 90, -90, 90, 0]),
        offset=deg([0, -90, 90, 0, 0, 180]),
        lower=deg([-170, -145, -135, -170, -170, -179]),
        upper=deg([170, 145, 135, 170, 170, 179]),
    )
