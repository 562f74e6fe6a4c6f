"""Learned components (flax.linen + optax): the self-supervised IK MLP of paper D, the action-
learning policy, and the box geometry of the detectors (``boxes``)."""

from jaxgrasp.learning import ik_mlp, train
from jaxgrasp.learning.ik_mlp import IKMLP, Task, make_task
from jaxgrasp.learning.train import Trainer, TrainResult, TrainSettings

__all__ = [
    "IKMLP",
    "Task",
    "TrainResult",
    "TrainSettings",
    "Trainer",
    "ik_mlp",
    "make_task",
    "train",
]
