"""Pure-JAX kinematics of DH chains (imports neither OpenCV nor MuJoCo)."""

from jaxgrasp.kinematics import se3
from jaxgrasp.kinematics.chain import CONVENTIONS, DHChain, check_q, dh_chain
from jaxgrasp.kinematics.fk import fk, fk_and_jacobian, jacobian, link_frames
from jaxgrasp.kinematics.ik import IKResult, ik

__all__ = [
    "CONVENTIONS",
    "DHChain",
    "IKResult",
    "check_q",
    "dh_chain",
    "fk",
    "fk_and_jacobian",
    "ik",
    "jacobian",
    "link_frames",
    "se3",
]
