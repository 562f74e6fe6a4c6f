"""The cell of paper C's whole pipeline and one trial through it (``margot_grasp`` runs the
reproduction): ``Cell`` (the PRBT's scene with the metallic parts, the camera's fixed descent
and stereo move, the trained segmenter, the depth calibration), ``perceive`` (capture ->
tracking -> CLAHE -> segmentation -> contour -> depth -> grasp points, each module timed),
``reachable`` (the PRBT's IK for the grasp and pre-grasp) and ``execute`` (the MJX trials).

Units: metres, radians; images RGB uint8 (BGR for the OpenCV trackers).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:  # margot_grasp imports this module
    from jaxgrasp.experiments.margot_grasp import Config


class Seen(NamedTuple):
    """What the pipeline made of one trial: the grasp (x, y, yaw, opening) in the base frame
    (zeros where none), whether every module gave an output, the part's centre as seen (x, y)
    [m], the measured depth and its truth [m], the mask's IoU with the truth, the tracked box's
    IoU with the true box, and why it stopped (empty when it did not)."""

    grasp: np.ndarray
    ok: bool
    centre_xy: np.ndarray
    depth_m: float
    true_depth_m: float
    mask_iou: float
    track_iou: float
    failure: str


class Cell:
    """The scene, the fixed camera path and the modules of one config."""

    def __init__(self, cfg: Config):
        import mujoco

        import jaxgrasp as jg
        from jaxgrasp.experiments import margot_depth, salient_segmenter
        from jaxgrasp.sim import scene

        self.cfg, self.scene = cfg, scene
        self.chain = jg.robots.load(cfg.robot)
        self.cam = jg.perception.PinholeCamera.from_dfov(
            cfg.camera.width, cfg.camera.height, cfg.camera.dfov_deg
        )
        self.T_fc = np.eye(4)
        self.T_fc[2, 3] = cfg.camera.flange_offset_m
        t = cfg.table
        self.table = scene.Table(tuple(t.center), tuple(t.half_extents), t.height)
        away = (5.0, 5.0, -5.0)
        objs = [
            scene.SceneObject(
                p.name,
                p.shape,
                tuple(p.size),
                away,
                material=p.material,
                # polished steel renders near white at 0.8 (specular 1): a darker grey for it
                rgba=(0.6, 0.6, 0.62, 1) if p.material == "metallic" else (0.8, 0.8, 0.82, 1),
                sides=6,
            )
            for p in cfg.parts
        ]
        objs += [
            scene.SceneObject(
                "bolt",
                "cylinder",
                (0.012, 0.02),
                away,
                material="metallic",
                rgba=(0.6, 0.6, 0.62, 1),
            ),
            scene.SceneObject(
                "grey_block",
                "box",
                (0.02, 0.02, 0.015),
                away,
                material="matte",
                rgba=(0.5, 0.5, 0.52, 1),
                paintable=True,
            ),
            scene.SceneObject(
                "mat", "box", (0.3, 0.3, 0.002), away, material="metallic", rgba=(0.4, 0.4, 0.42, 1)
            ),
        ]
        xml = scene.build_scene(
            self.chain, objs, camera=self.cam, T_flange_cam=self.T_fc, table=self.table
        )
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.renderer = scene.EyeInHandCamera(self.model, self.cam)
        self.segmenter = salient_segmenter.load(cfg.segmenter)
        # the camera path is the same every trial: the descent ends at the left view
        c = np.asarray(t.center, float)
        heights = np.linspace(*cfg.heights_m, cfg.n_frames)
        shift = np.eye(4)
        shift[0, 3] = -0.5 * cfg.baseline_m
        poses = np.stack([scene.look_down_pose(c, t.height + h) @ shift for h in heights])
        self.q_path = scene.q_for_camera_pose(self.chain, poses, self.T_fc)
        self.q_right = scene.baseline_move(self.chain, self.q_path[-1], self.T_fc, cfg.baseline_m)
        self.T_base_cam = scene.camera_pose(self.chain, self.q_path[-1], self.T_fc)
        mcfg = margot_depth.Config(
            experiment="margot-depth",
            robot=cfg.robot,
            camera=cfg.camera,
            table=cfg.table,
            baselines_m=[cfg.baseline_m],
            distances_m=[min(cfg.heights_m) - 0.03],
            calibration_distances_m=list(np.round(np.linspace(0.3, 0.5, 5), 3)),
            objects=[margot_depth.ObjectConfig("none", "box", [0.01, 0.01, 0.01])],
        )
        self.mcfg = mcfg
        self.key_light = self.model.light_pos[0].copy()

    def calibrate(self, out: Path):
        from jaxgrasp.experiments import margot_depth

        self.calibration, _, self.n_disp = margot_depth.calibrate(
            self.mcfg, self.cfg.baseline_m, out
        )

    def place(self, rng: np.random.Generator, k: int) -> np.ndarray:
        """Puts part k at a random pose (returned: x, y, yaw), the distractors beside it, the
        others away; draws the mat's grey and the key light."""
        m, cfg = self.model, self.cfg
        top = self.table.height + 0.004  # the mat's top
        body = lambda name: m.geom_bodyid[self.renderer.geom_id(name)]  # noqa: E731
        for p in cfg.parts:
            m.body_pos[body(p.name)] = (5.0, 5.0, -5.0)
        c = np.asarray(cfg.table.center, float)
        m.body_pos[body("mat")] = [*c, self.table.height + 0.002]
        m.mat_rgba[m.geom_matid[self.renderer.geom_id("mat")]] = np.r_[
            rng.uniform(0.12, 0.6) * np.ones(3), 1
        ]
        p = cfg.parts[k]
        pose = np.r_[
            c + rng.uniform(-cfg.placement_m, cfg.placement_m, 2), rng.uniform(-np.pi, np.pi)
        ]
        quat = lambda a: [np.cos(a / 2), 0, 0, np.sin(a / 2)]  # noqa: E731
        m.body_pos[body(p.name)] = [pose[0], pose[1], top + p.size[-1]]
        m.body_quat[body(p.name)] = quat(pose[2])
        a0 = rng.uniform(-np.pi, np.pi)
        for j, (name, hh) in enumerate((("bolt", 0.02), ("grey_block", 0.015))):
            a = a0 + j * rng.uniform(2.0, 4.3)
            r = rng.uniform(0.1, 0.13)
            m.body_pos[body(name)] = [pose[0] + r * np.cos(a), pose[1] + r * np.sin(a), top + hh]
            m.body_quat[body(name)] = quat(rng.uniform(-np.pi, np.pi))
        m.mat_rgba[m.geom_matid[self.renderer.geom_id("grey_block")]] = np.r_[
            rng.uniform(0.3, 0.7) * np.ones(3), 1
        ]
        m.light_pos[0] = self.key_light + rng.uniform([-0.6, -0.8, -0.3], [0.3, 0.8, 0.3])
        d = np.r_[c, top] - m.light_pos[0]
        m.light_dir[0] = d / np.linalg.norm(d)
        return pose

    def close(self) -> None:
        self.renderer.close()


def _box(mask: np.ndarray):
    ys, xs = np.nonzero(mask)
    return (int(xs.min()), int(ys.min()), int(np.ptp(xs)) + 1, int(np.ptp(ys)) + 1)


def perceive(cell: Cell, k: int, times: dict) -> Seen:
    """The pipeline on the placed scene (part k), modules timed into ``times`` (lists of s)."""
    import cv2

    import jaxgrasp as jg
    from jaxgrasp.perception.track import Tracker, box_iou

    cfg, r = cell.cfg, cell.renderer
    gid = r.geom_id(cfg.parts[k].name)

    def none(why: str, iou: float = 0.0, track: float = 0.0) -> Seen:
        return Seen(np.zeros(4), False, np.full(2, np.nan), np.nan, np.nan, iou, track, why)

    first = r.render(cell.q_path[0])
    if (first.segmentation == gid).sum() < 30:
        return none("not in the first frame")
    tracker = Tracker(cfg.tracker, sift_recovery=True)
    tracker.init(first.rgb[..., ::-1].copy(), _box(first.segmentation == gid))
    for j, q in enumerate(cell.q_path[1:], start=1):
        last = j == len(cell.q_path) - 1
        t0 = time.perf_counter()
        frame = r.render(q, rgb_only=not last)
        times["capture"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        step = tracker.update(frame.rgb[..., ::-1].copy())
        times["tracking"].append(time.perf_counter() - t0)
    truth = frame.segmentation == gid
    track = box_iou(step.box, _box(truth)) if truth.any() else 0.0
    if step.box is None:
        return none("target lost", track=track)
    t0 = time.perf_counter()
    pre = jg.perception.clahe(frame.rgb, color_order="rgb")
    times["preprocessing"].append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    mask = cell.segmenter.segment(pre, step.box).mask
    times["segmentation"].append(time.perf_counter() - t0)
    iou = jg.perception.mask_iou(mask, truth)
    if mask.sum() < 30:
        return none("empty mask", iou=iou, track=track)
    t0 = time.perf_counter()
    contour = jg.perception.largest_contour(mask.astype(np.uint8) * 255)
    moments = jg.perception.shape_moments(contour)
    times["geometric analysis"].append(time.perf_counter() - t0)
    right = r.render(cell.q_right, rgb_only=True)
    t0 = time.perf_counter()
    disp = jg.perception.stereo_disparity(
        frame.rgb, right.rgb, num_disparities=cell.n_disp, block_size=5, wls=True, subpixel=True
    )
    inner = cv2.erode(mask.astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    d = float(np.nanmedian(disp[inner])) if np.isfinite(disp[inner]).any() else np.nan
    z = float(cell.calibration.depth(d)) if np.isfinite(d) else np.nan
    times["depth"].append(time.perf_counter() - t0)
    z_true = float(np.median(frame.depth[inner])) if inner.any() else np.nan
    if not np.isfinite(z):
        return none("no disparity on the part", iou=iou, track=track)
    to_base = lambda uv: (cell.T_base_cam @ np.r_[cell.cam.backproject(uv, np.array(z)), 1])[:2]  # noqa: E731
    centre = to_base(np.array(moments.centroid, float))
    t0 = time.perf_counter()
    g = _grasp(cell, contour, z)
    times["grasp determination"].append(time.perf_counter() - t0)
    if g is None:
        return Seen(np.zeros(4), False, centre, z, z_true, iou, track, "no antipodal grasp")
    p1, p2 = to_base(g[0]), to_base(g[1])
    mid, line = 0.5 * (p1 + p2), p2 - p1
    grasp = np.r_[mid, np.arctan2(line[1], line[0]) - 0.5 * np.pi, np.linalg.norm(line)]
    return Seen(grasp, True, centre, z, z_true, iou, track, "")


def _grasp(cell: Cell, contour: np.ndarray, z_m: float):
    """The best antipodal pair's contact points (2, 2) [px], or None."""
    import jaxgrasp as jg

    scale = z_m / cell.cam.fx  # metres per pixel at the part's top
    pts, pmask = jg.grasp.pad_contours([contour], n_points=512)
    g = jg.grasp.antipodal_grasps(
        pts,
        mask=pmask,
        scale=scale,
        mu=cell.cfg.mu,
        gripper_width=cell.cfg.gripper.max_opening - 0.01,
        pad_length=cell.cfg.pad_length_m,
        top_k=1,
    )
    if not bool(np.asarray(g.valid)[0, 0]):
        return None
    return np.stack([np.asarray(g.p1)[0, 0], np.asarray(g.p2)[0, 0]]) / scale


def reachable(cell: Cell, grasps: np.ndarray, pad_z_m: np.ndarray) -> np.ndarray:
    """(N,) whether the PRBT reaches both the grasp pose (its TCP at the pads' centre, the jaws
    closing along the grasp line, pointing down) and the pre-grasp 10 cm above it: one batched
    ``jg.ik`` solve of the flange poses."""
    import jax

    import jaxgrasp as jg

    yaw = grasps[:, 2]
    y_axis = np.c_[-np.sin(yaw), np.cos(yaw), np.zeros_like(yaw)]  # the jaws' closing axis
    z_axis = np.tile([0.0, 0.0, -1.0], (len(yaw), 1))
    T = np.tile(np.eye(4), (2 * len(yaw), 1, 1))
    for half, dz in ((slice(0, len(yaw)), 0.0), (slice(len(yaw), None), 0.10)):
        T[half, :3, 0] = np.cross(y_axis, z_axis)
        T[half, :3, 1], T[half, :3, 2] = y_axis, z_axis
        T[half, :3, 3] = np.c_[grasps[:, :2], pad_z_m + dz]
    T_tcp_flange = np.eye(4)
    T_tcp_flange[2, 3] = -cell.cfg.tcp_offset_m
    flange = cell.chain.flange()
    r = jg.ik(
        flange,
        jax.numpy.asarray(T @ T_tcp_flange, flange.dtype),
        key=jax.random.key(0),
        num_seeds=32,
    )
    ok = np.asarray(r.success)
    return ok[: len(yaw)] & ok[len(yaw) :]


def execute(cfg: Config, k: int, poses: np.ndarray, grasps: np.ndarray) -> np.ndarray:
    """(N,) MJX trial successes of part k at the true ``poses`` (N, 3) with ``grasps`` (N, 4),
    both in the base frame (moved to the trial's origin at the table centre), in fixed chunks."""
    from jaxgrasp.sim import grasp_trials as G

    p = cfg.parts[k]
    obj = G.TrialObject(p.shape, tuple(p.size), mass=p.mass, sides=6)
    trials = G.GraspTrials(obj, gripper=cfg.gripper.build(), friction=cfg.friction)
    c = np.r_[cfg.table.center, 0.0]
    out = []
    for s in range(0, len(poses), cfg.chunk):
        idx = np.arange(s, s + cfg.chunk) % len(poses)  # padded by repeats: one compiled shape
        g = grasps[idx] - np.r_[c[:2], 0.0, 0.0]
        res = trials.run(poses[idx] - c, g)
        out.append(np.asarray(res["success"])[: min(cfg.chunk, len(poses) - s)])
    return np.concatenate(out)
