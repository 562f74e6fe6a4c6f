"""Paper reproductions behind ``jaxgrasp reproduce``: one module per paper table, config in,
report out. (They live in the package so that the installed command can import them; their
configs are the repository's ``configs/``, installed as the package data ``jaxgrasp.configs``.)"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

# a real folder both in a checkout (editable install) and in site-packages (wheel)
CONFIG_DIR = Path(str(resources.files("jaxgrasp.configs")))

# The simulator versions the committed results under experiments/results/ were produced with (the
# repository's constraints.txt pins the same; a test checks that they agree). A newer MuJoCo
# settles the dropped trays differently, so a run under it gives other scenes: its rates can be
# compared with the committed ones only as samples, never episode for episode.
RESULTS_VERSIONS = {"mujoco": "4.0.1", "mujoco-mjx": "3.17.0"}


def version_drift(installed: dict[str, str] | None = None) -> list[str]:
    """Messages for each simulator package whose installed version differs from RESULTS_VERSIONS.

    installed: package -> version (default: this environment's, as results.json records them).
    Returns an empty list when the environment matches the committed results."""
    if installed is None:
        from jaxgrasp.io import versions

        installed = versions()
    return [
        f"{pkg} {installed.get(pkg, 'not installed')} is installed; the committed results were "
        f"produced with {want} (pip install -c constraints.txt ...): simulated scenes and "
        "episode outcomes will differ from the committed logs"
        for pkg, want in RESULTS_VERSIONS.items()
        if installed.get(pkg, "not installed") != want
    ]


# name -> (module, default config file, what it reproduces)
REPRODUCTIONS = {
    "ik-mlp": (
        "jaxgrasp.experiments.ik_mlp",
        "ik_mlp_paper.yaml",
        "paper D, Table 3 + Fig. 10: self-supervised IK MLP (residual vs plain)",
    ),
    "margot-depth": (
        "jaxgrasp.experiments.margot_depth",
        "margot_depth.yaml",
        "paper C, Sec. 3.4 + Fig. 18 + Table 6: monocular depth from a moved eye-in-hand camera",
    ),
    "margot-segmentation": (
        "jaxgrasp.experiments.margot_segmentation",
        "margot_segmentation.yaml",
        "paper C, Table 3: U2Net salient-object segmentation, generic vs metallic fine-tuned",
    ),
    "margot-grasp": (
        "jaxgrasp.experiments.margot_grasp",
        "margot_grasp.yaml",
        "paper C, Table 6: the whole pipeline, tracking to a grasp in MuJoCo, on metallic parts",
    ),
    "margot-tracking": (
        "jaxgrasp.experiments.margot_tracking",
        "margot_tracking.yaml",
        "paper C, Table 4: the seven OpenCV trackers and SIFT re-acquisition, measured",
    ),
    "eye-in-hand-localization": (
        "jaxgrasp.experiments.eye_in_hand_localization",
        "eye_in_hand_localization.yaml",
        "paper A, Table 5: target localisation with the stereo-like eye-in-hand camera",
    ),
    "lfd-grasp": (
        "jaxgrasp.experiments.lfd_grasp",
        "lfd_grasp.yaml",
        "paper B, Table 5.4: grasp success per object (MJX trials of scored antipodal grasps)",
    ),
    "lfd-actions": (
        "jaxgrasp.experiments.lfd_actions",
        "lfd_actions.yaml",
        "paper B, Table 5.5: action primitives from rendered demonstrations (CNN-LSTM, vote)",
    ),
    "lfd-program": (
        "jaxgrasp.experiments.lfd_program",
        "lfd_program.yaml",
        "paper B end to end: demonstration -> program -> the FANUC picks and places in MuJoCo",
    ),
    "lfd-graspnet": (
        "jaxgrasp.experiments.lfd_graspnet",
        "lfd_graspnet.yaml",
        "paper B, Sec. 4.2.3: GraspNet from demonstrations and from MJX trials vs analytic, GG-CNN",
    ),
    "action-learning": (
        "jaxgrasp.experiments.action_learning",
        "action_learning.yaml",
        "paper A, Tables 6-7 + Fig. 17: self-correcting grasping in clutter (action learning)",
    ),
    "action-learning-rl": (
        "jaxgrasp.experiments.action_learning_rl",
        "action_learning_rl.yaml",
        "beyond paper A, Table 1: RL baseline (brax PPO, MJX) in the same trays vs action learning",
    ),
    "detection-a": (
        "jaxgrasp.experiments.detection",
        "detection_a.yaml",
        "paper A, Table 4: YOLOv3-style detector, SGDM / Adam / RMSProp, parallel detectors",
    ),
    "detection-b": (
        "jaxgrasp.experiments.detection",
        "detection_b.yaml",
        "paper B: YOLOv2-style grid detector (S x S x (B * 5 + C), B = 1, C = 4) on the table",
    ),
    "detection-d": (
        "jaxgrasp.experiments.detection",
        "detection_d.yaml",
        "paper D: SSD (k = 4) on a depthwise-separable backbone, parts and tools",
    ),
    "detection-eye-in-hand": (
        "jaxgrasp.experiments.detection",
        "detection_eye_in_hand.yaml",
        "paper A, Table 5's scene: a grid detector for the eye-in-hand localisation targets",
    ),
    "detection-assembly": (
        "jaxgrasp.experiments.detection",
        "detection_assembly.yaml",
        "paper D's cell: SSD on the assembly cell's own renders (handles and shanks apart)",
    ),
    "assembly-handover": (
        "jaxgrasp.experiments.assembly_handover",
        "assembly_handover.yaml",
        "paper D, Secs. 3-4 + Fig. 12: camera image to a handed-over part, SSD + IK MLP",
    ),
    "grasp-quality": (
        "jaxgrasp.experiments.grasp_quality",
        "grasp_quality.yaml",
        "beyond papers B/C: does the antipodal score predict physical success (MJX trials)",
    ),
}
