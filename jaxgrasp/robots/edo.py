"""Comau e.DO, 6 axes (paper D).

Source: Comau/eDO_core ``config/robot6.edo`` (controller DH) and paper D, Table 1, as checked in
shared ROBOTS.md (FK against the URDF at 1000 configurations, <= 0.003 mm). Paper D gives
d6 = 306.5 mm: the 174.5 mm flange plus a 132 mm gripper, modelled here as the tool
T_flange_tcp = Tz(132 mm). Joint limits from the controller.
"""

from jaxgrasp.kinematics.chain import DHChain, dh_chain
from jaxgrasp.robots._units import deg, mm, tz

TOOL_LENGTH_M = 0.132


def chain() -> DHChain:
    return dh_chain(
        d=mm([337, 0, 0, 268, 0, 174.5]),
        a=mm([0, 210.5, 0, 0, 0, 0]),
        alpha=deg([-90, 0, 90, -90, 90, 0]),
        offset=deg([0, -90, 90, 0, 0, 0]),
        lower=deg([-179, -99, -99, -179, -103.5, -179]),
        upper=deg([179, 99, 99, 179, 103.5, 179]),
        tool=tz(TOOL_LENGTH_M),
    )
