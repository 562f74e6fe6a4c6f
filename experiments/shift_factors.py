"""Which factors of the shifted test set cost a saved detector most: renders with TRAINING's
ranges except one group of fields taken from SHIFTED (object colours, ground shade, lighting,
sensor), 60 images per group (seed 7), scored with pycocotools (mAP@0.5, per class).

Run: ``MUJOCO_GL=egl python experiments/shift_factors.py OUT SCENE DETECTOR_FOLDER [N]``, e.g.
OUT /tmp/factors, SCENE table-b, DETECTOR_FOLDER experiments/results/detection_b_cpu/detectors/adam
(the renders are kept in OUT and reused).
"""

import dataclasses
import json
import multiprocessing as mp
import sys
from pathlib import Path

GROUPS = {
    "colours": ["hue_deg", "saturation", "value"],
    "ground": ["tray_grey"],
    "light": ["light_scale", "light_tilt_deg", "light_tint"],
    "sensor": ["noise_std", "blur_sigma_px"],
    "none": [],
    "all": None,
}


def one(args):
    out, scene, group, n = args
    from jaxgrasp.sim import detection_data as dd

    fields = GROUPS[group]
    if fields is None:
        r = dd.SHIFTED
    else:
        r = dataclasses.replace(dd.TRAINING, **{f: getattr(dd.SHIFTED, f) for f in fields})
    dd.write_dataset(f"{out}/{group}", n, seed=7, randomisation=r, scene=scene, progress=False)
    return group


if __name__ == "__main__":
    out, scene, det = sys.argv[1], sys.argv[2], sys.argv[3]
    n = int(sys.argv[4]) if len(sys.argv) > 4 else 60
    if not Path(f"{out}/all/annotations.json").exists():
        with mp.get_context("spawn").Pool(2) as p:
            p.map(one, [(out, scene, g, n) for g in GROUPS])
    from jaxgrasp.experiments import detection as ex
    from jaxgrasp.experiments import learned_detector as ld
    from jaxgrasp.perception import coco

    detector = ld.load(det)
    res = {}
    for g in GROUPS:
        path = Path(f"{out}/{g}/annotations.json")
        ds = coco.load_dataset(path)
        ids = [c["id"] for c in ds["categories"]]
        s = coco.evaluate(ds, ex.coco_detections(detector, ds, path.parent, ids))
        res[g] = round(s.map50, 3)
        print(g, res[g], {k: round(v["ap50"], 2) for k, v in s.per_class.items()}, flush=True)
    print(json.dumps(res))
