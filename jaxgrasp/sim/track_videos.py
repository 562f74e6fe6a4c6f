"""Rendered eye-in-hand videos for judging trackers (paper C, Table 4): the PRBT's camera
approaching a metallic target that slides on the table, while a plate passes between camera and
target (partly or wholly hiding it) among other objects.

Every frame comes with the box of the target's silhouette from MuJoCo's segmentation (the same
view rendered without the plate) and the share of it the plate leaves visible, so that
occlusions and re-appearances are known exactly.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxgrasp.sim import scene


@dataclasses.dataclass(frozen=True)
class VideoSpec:
    """One video's motion. Lengths [m], angles [rad], frames counted from 0.

    start_height_m / end_height_m: the camera above the table top at the first / last frame
    (the arm's approach); slide_m: how far the target slides over the video, along slide_yaw;
    occluder_frames: (first, last) frame of the plate's pass across the view (it crosses the
    target halfway); occluder_offset_m: the plate's path, sideways from the target's centre
    (0: it covers the target wholly; more: partly or not at all); occluder_height_m: the plate
    above the table top.
    """

    start_height_m: float = 0.50
    end_height_m: float = 0.30
    slide_m: float = 0.05
    slide_yaw: float = 0.0
    occluder_frames: tuple[int, int] = (15, 35)
    occluder_offset_m: float = 0.0
    occluder_height_m: float = 0.12
    n_frames: int = 60

    def __post_init__(self):
        if self.n_frames < 2:
            raise ValueError(f"n_frames must be >= 2, got {self.n_frames}")
        a, b = self.occluder_frames
        if not 0 <= a < b < self.n_frames:
            raise ValueError(f"occluder_frames must be 0 <= first < last < n_frames, got {(a, b)}")
        if min(self.start_height_m, self.end_height_m) < self.occluder_height_m + 0.05:
            raise ValueError("the camera must stay at least 5 cm above the occluder")


@dataclasses.dataclass(frozen=True)
class Video:
    """frames (N, H, W, 3) uint8 BGR (OpenCV's order, what the trackers take); boxes (N, 4)
    (x, y, w, h) [px] of the target's whole silhouette (the parts the plate hides included),
    -1 where fewer than 30 of its pixels are in view; visible (N,) share of that silhouette the
    plate leaves visible."""

    frames: np.ndarray
    boxes: np.ndarray
    visible: np.ndarray


def random_spec(rng: np.random.Generator, n_frames: int = 60) -> VideoSpec:
    """A spec with the slide's direction and length, the plate's path and timing drawn: half the
    videos hide the target wholly, the rest partly."""
    first = int(rng.integers(n_frames // 5, n_frames // 3))
    length = int(rng.integers(n_frames // 4, n_frames // 3))
    full = bool(rng.random() < 0.5)
    return VideoSpec(
        start_height_m=float(rng.uniform(0.45, 0.55)),
        end_height_m=float(rng.uniform(0.28, 0.33)),
        slide_m=float(rng.uniform(0.0, 0.06)),
        slide_yaw=float(rng.uniform(-np.pi, np.pi)),
        occluder_frames=(first, min(first + length, n_frames - 2)),
        # the plate (8 cm half width, nearer the camera, so larger in the image than on the table)
        # 7.5-9.5 cm off the block's centre hides part of it
        occluder_offset_m=0.0 if full else float(rng.uniform(0.075, 0.095)),
        n_frames=n_frames,
    )


def tracking_scene(chain, camera, T_flange_cam, table: scene.Table):
    """The scene's SceneObjects: a machined metal block (the target, "brushed"), a metallic bolt,
    two matte distractors and the occluding plate, placed per frame through ``model.body_pos``."""
    z = table.height
    cx, cy = table.center
    return [
        scene.SceneObject(
            "target",
            "box",
            (0.03, 0.02, 0.012),
            (cx, cy, z + 0.012),
            material="brushed",
            rgba=(0.62, 0.62, 0.65, 1.0),
        ),
        scene.SceneObject(
            "bolt",
            "cylinder",
            (0.012, 0.02),
            (cx + 0.09, cy + 0.06, z + 0.02),
            material="metallic",
            rgba=(0.55, 0.55, 0.58, 1.0),
        ),
        scene.SceneObject(
            "cap",
            "cylinder",
            (0.025, 0.01),
            (cx - 0.08, cy + 0.07, z + 0.01),
            material="matte",
            rgba=(0.2, 0.3, 0.6, 1.0),
        ),
        scene.SceneObject(
            "block",
            "box",
            (0.02, 0.02, 0.02),
            (cx + 0.07, cy - 0.08, z + 0.02),
            material="matte",
            rgba=(0.6, 0.4, 0.2, 1.0),
        ),
        scene.SceneObject(
            "plate",
            "box",
            (0.08, 0.08, 0.004),
            (cx, cy + 1.0, z + 0.12),
            material="matte",
            rgba=(0.35, 0.35, 0.3, 1.0),
        ),
    ]


def render_video(
    renderer: scene.EyeInHandCamera, chain, T_flange_cam, table: scene.Table, spec: VideoSpec
) -> Video:
    """Renders ``spec`` in a scene built from ``tracking_scene`` (its renderer given)."""
    model = renderer.model
    tid = renderer.geom_id("target")
    tb, pb = model.geom_bodyid[tid], model.geom_bodyid[renderer.geom_id("plate")]
    start_t, start_p = model.body_pos[tb].copy(), model.body_pos[pb].copy()
    cx, cy = table.center
    direction = np.array([np.cos(spec.slide_yaw), np.sin(spec.slide_yaw)])
    across = np.array([-direction[1], direction[0]])  # the plate crosses the slide
    a, b = spec.occluder_frames
    s_k = np.linspace(0.0, 1.0, spec.n_frames)
    heights = spec.start_height_m + s_k * (spec.end_height_m - spec.start_height_m)
    # the camera descends over the table centre, where the target starts (the arm does not
    # follow the slide: the tracker has to); one batched IK solve for the whole approach
    poses = np.stack([scene.look_down_pose((cx, cy), table.height + h) for h in heights])
    qs = scene.q_for_camera_pose(chain, poses, T_flange_cam)
    frames, boxes, visible = [], [], []
    try:
        for k, (s, q) in enumerate(zip(s_k, qs, strict=True)):
            xy = np.array([cx, cy]) + (s - 0.5) * spec.slide_m * direction
            model.body_pos[tb, :2] = xy
            if a <= k <= b:  # the plate's pass: from 0.15 m on one side to 0.15 m on the other
                u = (k - a) / (b - a)
                p = xy + spec.occluder_offset_m * direction + (u - 0.5) * 0.3 * across
                model.body_pos[pb] = [p[0], p[1], table.height + spec.occluder_height_m]
            else:
                model.body_pos[pb] = start_p
            f = renderer.render(q)
            mask = f.segmentation == tid
            whole = mask
            if a <= k <= b:  # the silhouette without the plate
                model.body_pos[pb] = start_p
                whole = renderer.render(q).segmentation == tid
            frames.append(f.rgb[..., ::-1].copy())
            visible.append(float(mask.sum() / whole.sum()) if whole.any() else 0.0)
            if whole.sum() >= 30:  # the box a tracker should report, hidden parts included
                ys, xs = np.nonzero(whole)
                boxes.append([xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1])
            else:
                boxes.append([-1, -1, -1, -1])
    finally:
        model.body_pos[tb], model.body_pos[pb] = start_t, start_p
    return Video(np.stack(frames), np.asarray(boxes, np.int32), np.asarray(visible))
