"""FANUC M-10iA (paper B).

Source: ros-industrial/fanuc ``fanuc_m10ia_support/urdf/m10ia_macro.xacro`` as checked in shared
ROBOTS.md. d1 is measured from base_link (the floor); FANUC's own world frame is 450 mm higher.
q follows the URDF joints, in which q3 = FANUC J3 + J2 (the controller's J2/J3 coupling); joints
3-6 turn the opposite way to the DH theta (sign -1). Limits are the URDF's, in radians. Reach
1420 mm.
"""

from jaxgrasp.kinematics.chain import DHChain, dh_chain
from jaxgrasp.robots._units import deg, mm


def chain() -> DHChain:
    return dh_chain(
        d=mm([450, 0, 0, 640, 0, 100]),
        a=mm([150, 600, 200, 0, 0, 0]),
        alpha=deg([-90, 0, -90, 90, -90, 0]),
        offset=deg([0, -90, 0, 0, 0, 0]),
        sign=[1, 1, -1, -1, -1, -1],
        lower=[-3.14, -1.57, -3.14, -3.31, -3.31, -6.28],
        upper=[3.14, 2.79, 4.61, 3.31, 3.31, 6.28],
    )
