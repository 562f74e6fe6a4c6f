"""Stereo beyond perfect renders: the disparity pipelines on pairs whose views differ as two real
cameras' do, and on a real camera pair with ground truth.

Pairs: paper C's margot-depth scene (configs/margot_depth.yaml: its five objects on the table,
matte, dark and metallic; the camera over the table centre at each of its distances, baseline
3 cm), ground truth from the left view's rendered depth projected into the right camera
(``stereo_eval.truth_from_depth``), each condition of ``stereo_eval.REAL_VIEW_DIFFERENCES``
applied; and Middlebury 2014's Motorcycle pair (real cameras, shipped with scikit-image, a test
dependency), as it is. Scores (``stereo_eval.disparity_scores``): density, bad-1, bad-2 (missing
pixels counted as bad) and the mean error of the pixels with an estimate.

Methods: plain SGBM (the same matcher, no WLS, no refinement); SGBM + WLS with the filter's
confidence mask and the plain Lucas-Kanade refinement (``stereo_disparity``'s former default);
and ``stereo_disparity``'s default (SGBM's matches kept, the WLS filter filling where SGBM has
none, the robust refinement), with and without the refinement.

Run: ``MUJOCO_GL=egl python experiments/stereo_realism.py OUT`` (writes OUT/results.json and
OUT/report.md).
"""

import json
import sys
from pathlib import Path

import cv2
import numpy as np

from jaxgrasp import config
from jaxgrasp import perception as P
from jaxgrasp.experiments import CONFIG_DIR
from jaxgrasp.experiments import margot_depth as M
from jaxgrasp.perception import stereo_eval as E

BASELINE_M = 0.03


def former_default(L, R, n_disp, block):
    """``stereo_disparity`` as it was: WLS output masked by its confidence, plain refinement."""
    m = cv2.StereoSGBM_create(0, n_disp, block, P1=8 * block**2, P2=32 * block**2,
                              uniquenessRatio=10, speckleWindowSize=100, speckleRange=2,
                              disp12MaxDiff=1, mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)  # fmt: skip
    dl = m.compute(L, R)
    f = cv2.ximgproc.createDisparityWLSFilter(m)
    f.setLambda(8000.0)
    f.setSigmaColor(1.5)
    out = f.filter(dl, L, disparity_map_right=cv2.ximgproc.createRightMatcher(m).compute(R, L))
    out = out.astype(np.float32) / 16.0
    out[(f.getConfidenceMap() <= 0) | (out <= 0)] = np.nan
    out[:, :n_disp] = np.nan
    return P.refine_subpixel(L, R, out, window=max(block, 7))


def methods(L, R, n_disp, block=5):
    kw = dict(num_disparities=n_disp, block_size=block)
    return {
        "SGBM": P.stereo_disparity(L, R, wls=False, subpixel=False, **kw),
        "former default (WLS confidence mask, plain refinement)": former_default(
            L, R, n_disp, block
        ),
        "default without refinement": P.stereo_disparity(L, R, subpixel=False, **kw),
        "default": P.stereo_disparity(L, R, **kw),
    }


def rendered_pairs(cfg):
    """(left grey, right grey, truth [px], distance) over the table centre at each distance."""
    from jaxgrasp.sim import scene

    rig = M.Rig(cfg, M.layout(cfg))
    cam = rig.cam
    with rig.renderer:
        for z in cfg.distances_m:
            q_l, q_r = rig.pair_q(tuple(cfg.table.center), z, BASELINE_M)
            f_l, f_r = rig.renderer.render(q_l), rig.renderer.render(q_r)
            T_lr = np.linalg.inv(scene.camera_pose(rig.chain, q_l, rig.T_fc)) @ scene.camera_pose(
                rig.chain, q_r, rig.T_fc
            )
            truth, dy = E.truth_from_depth(f_l.depth, cam.fx, cam.fy, cam.cx, cam.cy, T_lr)
            grey = lambda f: cv2.cvtColor(f.rgb, cv2.COLOR_RGB2GRAY)  # noqa: E731
            yield grey(f_l), grey(f_r), truth, z, float(np.nanmax(np.abs(dy)))


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    cfg = config.load(CONFIG_DIR / "margot_depth.yaml", M.Config)
    n_disp = P.num_disparities_for_baseline(BASELINE_M)
    scores = {}  # condition -> method -> list of DisparityScores
    notes = []
    for L0, R0, truth, z, dy in rendered_pairs(cfg):
        notes.append(
            f"rendered pair at {z:.2f} m: largest vertical offset of the truth {dy:.3f} px"
        )
        for k, (name, diff) in enumerate(E.REAL_VIEW_DIFFERENCES.items()):
            L, R = E.apply_view_difference(L0, R0, diff, seed=k)
            for meth, disp in methods(L, R, n_disp).items():
                scores.setdefault(f"rendered, {name}", {}).setdefault(meth, []).append(
                    E.disparity_scores(disp, truth)
                )
    try:
        import skimage.data

        left, right, truth = skimage.data.stereo_motorcycle()
        L = cv2.cvtColor(left, cv2.COLOR_RGB2GRAY)
        R = cv2.cvtColor(right, cv2.COLOR_RGB2GRAY)
        for meth, disp in methods(L, R, 64).items():
            scores.setdefault("Middlebury Motorcycle (real)", {})[meth] = [
                E.disparity_scores(disp, truth)
            ]
    except ImportError as e:  # report it and go on with the rendered set
        notes.append(f"Motorcycle pair not scored: {e}")
    mean = {
        cond: {m: {k: float(np.mean([getattr(s, k) for s in v])) for k in v[0].as_dict()}
               for m, v in per.items()}
        for cond, per in scores.items()
    }  # fmt: skip
    rows = [
        "| pairs | method | density | bad-1 | bad-2 | mean error [px] |",
        "|---|---|---|---|---|---|",
    ]
    for cond, per in mean.items():
        for m, s in per.items():
            rows.append(f"| {cond} | {m} | {s['density']:.3f} | {s['bad1']:.3f} | "
                        f"{s['bad2']:.3f} | {s['mean_error_px']:.3f} |")  # fmt: skip
    tmp = out / "results.json.tmp"
    tmp.write_text(json.dumps({"baseline_m": BASELINE_M, "num_disparities": n_disp,
                               "scores": mean, "notes": notes}, indent=1))  # fmt: skip
    tmp.replace(out / "results.json")
    (out / "report.md").write_text("\n".join(rows + [""] + [f"- {n}" for n in notes]) + "\n")
    print("\n".join(rows))


if __name__ == "__main__":
    main(Path(sys.argv[1]))
