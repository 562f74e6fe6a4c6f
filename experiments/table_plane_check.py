"""Where an outline's centroid back-projects best: paper B's four objects at random poses up to
0.1 m off the table centre, their centroids carried through the render's camera to the plane of
the top face and to three quarters of the height, for MuJoCo's true silhouettes and for the
committed detection-b detector's GrabCut outlines. Prints the median position error [mm] of
each (the table in docs/grasping.md and experiments/table_perception.py's docstring).

    MUJOCO_GL=egl python experiments/table_plane_check.py
"""

import numpy as np

from jaxgrasp.experiments import learned_detector as ld
from jaxgrasp.perception import shape_moments
from jaxgrasp.sim import detection_data as dd

DETECTOR = "experiments/results/detection_b_cpu/detectors/adam"


def main(n_poses: int = 12, seed: int = 1) -> None:
    renderer = dd.SCENES["table-b"]()
    detector = ld.load(DETECTOR, score_threshold=0.3, masks="grabcut")
    rng = np.random.default_rng(seed)
    for o in renderer.objects:
        err = {(src, f): [] for src in ("true", "grabcut") for f in (1.0, 0.75)}
        for _ in range(n_poses):
            pose = (*rng.uniform(-0.1, 0.1, 2), rng.uniform(-np.pi, np.pi))
            view = renderer.view(rng, dd.TRAINING, {o.name: pose}, others=3)
            masks = {"true": next(a["mask"] for a in view.annotations if a["category"] == o.name)}
            mine = [d for d in detector.detect(view.rgb) if d.label == o.name]
            if mine:
                masks["grabcut"] = max(mine, key=lambda d: d.confidence).mask
            for src, mask in masks.items():
                c = np.asarray(shape_moments(mask.astype(np.uint8)).centroid)
                for f in (1.0, 0.75):
                    p = view.camera.table_point(c, 2 * o.half_height * f)
                    err[src, f].append(1e3 * np.hypot(p[0] - pose[0], p[1] - pose[1]))
        print(o.name, ", ".join(f"{src} at {f:g} of the height: {np.median(e):.2f} mm"
                                for (src, f), e in err.items()))  # fmt: skip
    renderer.close()


if __name__ == "__main__":
    main()
