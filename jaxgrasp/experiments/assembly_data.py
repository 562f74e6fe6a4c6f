"""Detection renders of paper D's assembly cell (``jaxgrasp.sim.assembly_cell``), for the SSD of
the assembly pipeline: paper D's dataset variant, its five parts and tools with the tools'
handles and shanks labelled apart (seven classes), seen by the cell's own fixed 1280 x 720
camera with the arm at standby.

Per image (``detection_data.Randomisation`` draws, as the other scenes): ``r.objects`` of the
five parts (capped at five) at random poses in the cell's placement sector; ``distractors``
(lo, hi) of the Allen key, wrench and pliers beside them, in the image but never annotated
(paper D's training images held none: the default (0, 0)); each object painted a colour drawn
independently of its class; the table's grey level; the key light's intensity, tint and
direction; sensor noise and blur. The camera does not move (paper D's is fixed). Importing this
module registers ``detection_data.SCENES["assembly-d"]`` (no distractors) and
``"assembly-d-distractors"`` (zero to three of them unlabelled in every image).
"""

from __future__ import annotations

import functools

import numpy as np

from jaxgrasp.sim import assembly_cell as ac
from jaxgrasp.sim import detection_data as dd
from jaxgrasp.sim.table_scenes import class_names

CLASS_NAMES = class_names(ac.PARTS)  # seven: the tools' handles and shanks apart


class AssemblyRenderer:
    """``sample(rng, r) -> (rgb, annotations)`` of the assembly cell (module docstring).

    Args:
      distractors: (lo, hi) distractors per image, inclusive (unlabelled).
      min_visible_px: labels with fewer visible pixels are not annotated.
      cfg: the cell's settings.
    """

    def __init__(self, distractors: tuple = (0, 0), min_visible_px: int = 40,
                 cfg: ac.AssemblyConfig = ac.AssemblyConfig()):  # fmt: skip  # noqa: B008
        lo, hi = distractors
        if not 0 <= lo <= hi <= len(ac.DISTRACTORS):
            raise ValueError(f"distractors must be (lo, hi) with 0 <= lo <= hi <= "
                             f"{len(ac.DISTRACTORS)}, got {distractors}")  # fmt: skip
        self.distractors = (int(lo), int(hi))
        self.min_visible_px = int(min_visible_px)
        self.cell = ac.AssemblyCell(cfg)
        self.class_names = CLASS_NAMES
        m = self.cell.model
        # geom id -> (object index, class index or -1: not annotated); the last row: background
        self._owner = np.full((m.ngeom + 1, 2), -1, np.int64)
        for i, obj in enumerate(ac.OBJECTS):
            for k, label in enumerate(obj.labels):
                cls = CLASS_NAMES.index(label) if label in CLASS_NAMES else -1
                self._owner[m.geom(f"obj{i}_p{k}").id] = (i, cls)
        self._key = m.light("key").id
        self._diffuse0 = m.light_diffuse.copy()
        self._table_mat = m.material("table_mat").id
        self._centre = np.array([*np.mean(cfg.marks, axis=0), 0.0])  # the key light aims here

    def sample(self, rng: np.random.Generator, r: dd.Randomisation = dd.TRAINING) -> tuple:
        """One image: (rgb (720, 1280, 3) uint8, [annotation dicts without ids]) as
        ``detection_data.TrayRenderer.sample``; one annotation per (part, label) seen."""
        cell, m = self.cell, self.cell.model
        lo, hi = r.objects
        n_parts = int(rng.integers(min(lo, len(ac.PARTS)), min(hi, len(ac.PARTS)) + 1))
        n_dis = int(rng.integers(self.distractors[0], self.distractors[1] + 1))
        cell.place(cell.random_layout(rng, n_parts, n_dis))
        for i in range(len(ac.OBJECTS)):
            m.mat_rgba[m.material(f"obj{i}_mat").id, :3] = dd.random_colour(rng, r)
        m.mat_rgba[self._table_mat, :3] = dd.uniform(rng, r.tray_grey)
        m.light_diffuse[:] = (self._diffuse0 * dd.uniform(rng, r.light_scale)
                              * (1.0 + rng.uniform(-r.light_tint, r.light_tint, 3)))  # fmt: skip
        tilt, az = np.radians(dd.uniform(rng, r.light_tilt_deg)), rng.uniform(-np.pi, np.pi)
        d = np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), -np.cos(tilt)])
        m.light_dir[self._key] = d
        m.light_pos[self._key] = self._centre - 1.6 * d
        rgb = dd.sensor_noise(rng, cell.render(), r)
        owner = self._owner[np.where((seg := cell.render(segmentation=True)) >= 0, seg, m.ngeom)]
        anns = []
        placed = [ac.OBJECTS.index(o) for o in ac.OBJECTS if o.name in cell.placed]
        for i in placed:
            for c in dict.fromkeys(CLASS_NAMES.index(x) for x in ac.OBJECTS[i].labels
                                   if x in CLASS_NAMES):  # fmt: skip
                mask = (owner[..., 0] == i) & (owner[..., 1] == c)
                if int(mask.sum()) >= self.min_visible_px:
                    anns.append(dd.annotation(CLASS_NAMES[c], mask))
        return rgb, anns

    def close(self) -> None:
        self.cell.close()


dd.register_scene("assembly-d", AssemblyRenderer, CLASS_NAMES)
dd.register_scene("assembly-d-distractors", functools.partial(AssemblyRenderer, (0, 3)),
                  CLASS_NAMES)  # fmt: skip
