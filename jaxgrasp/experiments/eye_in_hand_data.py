"""Detection renders of paper A's eye-in-hand localisation scene (``eye-in-hand-localization``):
its tray and targets seen by the camera on the MELFA's flange, for a learned detector that
takes the place of the classical segmentation there (``--set detector=FOLDER``).

Per image (``detection_data.Randomisation`` draws, as the other scenes): one to three of the
reproduction's targets (beam, sponge, bottle, ring, block as its config lists them) at random
positions in the tray and random yaws, apart from each other; each painted a colour drawn
independently of its class; the tray's grey level; the key light's intensity, tint and
direction; the camera looking down from the reproduction's height +- 3 cm, shifted up to one
stereo baseline along its x axis and 2 cm across (the left and right views of the pair both
lie in that range), its yaw as the reproduction's; sensor noise and blur. Importing this
module registers it as ``detection_data.SCENES["eye-in-hand"]``.
"""

from __future__ import annotations

import numpy as np

from jaxgrasp.sim import detection_data as dd

MAX_TARGETS = 3


def default_config():
    """The packaged ``eye_in_hand_localization.yaml`` (its targets, tray and camera)."""
    from jaxgrasp import config as config_lib
    from jaxgrasp.experiments import CONFIG_DIR
    from jaxgrasp.experiments import eye_in_hand_localization as eih

    return config_lib.load(CONFIG_DIR / "eye_in_hand_localization.yaml", eih.Config)


class EyeInHandRenderer:
    """``sample(rng, r) -> (rgb, annotations)`` over the localisation scene (module docstring).

    Args:
      cfg: an ``eye_in_hand_localization.Config`` (default: the packaged one).
      min_visible_px: objects with fewer visible pixels are not annotated.
    """

    def __init__(self, cfg=None, min_visible_px: int = 40):
        import mujoco

        from jaxgrasp.experiments import eye_in_hand_localization as eih
        from jaxgrasp.sim import scene

        self.cfg = cfg or default_config()
        built = eih.scene_model(self.cfg, paintable=True)
        self.chain, cam, self.T_fc, self.objects, self.model = built
        self.class_names = tuple(o.name for o in self.objects)
        self.min_visible_px = int(min_visible_px)
        self.camera = scene.EyeInHandCamera(self.model, cam)
        m = self.model
        self._body = [m.geom_bodyid[self.camera.geom_id(o.name)] for o in self.objects]
        self._geom_object = np.full(m.ngeom + 1, -1, np.int64)  # geom id -> object index
        for k, o in enumerate(self.objects):
            self._geom_object[self.camera.geom_id(o.name)] = k
        self._park = m.body_pos[self._body].copy()
        self._key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_LIGHT, "key")
        self._diffuse0 = m.light_diffuse.copy()
        self._tray_mat = m.material("tray_mat").id
        # a footprint radius per target [m]: the half diagonal of its top view
        self._radius = [float(np.hypot(*o.size[:2])) if o.shape == "box" else float(o.size[0])
                        for o in self.objects]  # fmt: skip

    def _place(self, rng: np.random.Generator, r: dd.Randomisation) -> list[int]:
        m, t = self.model, self.cfg.tray
        m.body_pos[self._body] = self._park
        n = int(rng.integers(1, min(MAX_TARGETS, len(self.objects)) + 1))
        chosen = [int(k) for k in rng.choice(len(self.objects), n, replace=False)]
        placed: list[tuple[np.ndarray, float]] = []
        for k in chosen:
            o, rad = self.objects[k], self._radius[k]
            half = np.asarray(t.half_extents) - rad - 0.01  # clear of the walls
            for _ in range(50):  # rejection: apart from the ones already placed
                xy = np.asarray(t.center) + rng.uniform(-1, 1, 2) * np.maximum(half, 0.0)
                if all(np.linalg.norm(xy - p) > rad + r + 0.005 for p, r in placed):
                    break
            placed.append((xy, rad))
            yaw = rng.uniform(-np.pi, np.pi)
            m.body_pos[self._body[k]] = [*xy, o.half_height]
            m.body_quat[self._body[k]] = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
            m.mat_rgba[m.material(f"{o.name}_mat").id, :3] = dd.random_colour(rng, r)
        return chosen

    def sample(self, rng: np.random.Generator, r: dd.Randomisation = dd.TRAINING) -> tuple:
        """One image: (rgb (H, W, 3) uint8, [annotation dicts without ids]) as
        ``detection_data.TrayRenderer.sample``."""
        from jaxgrasp.sim import scene

        m, cfg = self.model, self.cfg
        chosen = self._place(rng, r)
        m.mat_rgba[self._tray_mat, :3] = dd.uniform(rng, r.tray_grey)
        m.light_diffuse[:] = (self._diffuse0 * dd.uniform(rng, r.light_scale)
                              * (1.0 + rng.uniform(-r.light_tint, r.light_tint, 3)))  # fmt: skip
        tilt, az = np.radians(dd.uniform(rng, r.light_tilt_deg)), rng.uniform(-np.pi, np.pi)
        d = np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), -np.cos(tilt)])
        m.light_dir[self._key] = d
        m.light_pos[self._key] = np.array([*cfg.tray.center, 0.0]) - 1.6 * d
        shift = np.array([rng.uniform(0.0, cfg.baseline_m), rng.uniform(-0.02, 0.02)])
        T = scene.look_down_pose(np.asarray(cfg.tray.center), cfg.camera_height_m
                                 + rng.uniform(-0.03, 0.03))  # fmt: skip
        T[:3, 3] += T[:3, :2] @ shift  # along the camera's x (the stereo shift) and y
        frame = self.camera.render(scene.q_for_camera_pose(self.chain, T, self.T_fc))
        rgb = dd.sensor_noise(rng, frame.rgb, r)
        owner = self._geom_object[frame.segmentation]
        anns = []
        for k in chosen:
            mask = owner == k
            if int(mask.sum()) >= self.min_visible_px:
                anns.append(dd.annotation(self.class_names[k], mask))
        return rgb, anns

    def close(self) -> None:
        self.camera.close()


dd.register_scene("eye-in-hand", EyeInHandRenderer, [t.name for t in default_config().targets])
