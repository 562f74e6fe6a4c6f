"""Paper D's calibration in the assembly cell: the image -> table homography from the four
marks, its error over the marks' hull of the table (``AssemblyCell.table_error``) from the
camera's exact projections, from the marks' rendered centroids and with click noise; and the
time of one detection render of the cell (``assembly-d``).

    MUJOCO_GL=egl python experiments/assembly_calibration.py [--out DIR]

Writes ``assembly_calibration.json`` and ``.md`` into DIR (default out/assembly_calibration).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from jaxgrasp.io import versions, write_json_atomic, write_text_atomic
from jaxgrasp.perception.camera import homography


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="out/assembly_calibration", help="output folder")
    args = ap.parse_args()
    from jaxgrasp.experiments import assembly_data as ad
    from jaxgrasp.sim import detection_data as dd
    from jaxgrasp.sim.assembly_cell import AssemblyCell

    cell = AssemblyCell()
    try:
        cell.place({})
        marks = np.asarray(cell.cfg.marks, np.float64)
        rows = {
            "exact projections": cell.table_error(
                homography(cell.project(np.c_[marks, np.zeros(4)]), marks)
            ),
            "rendered centroids": cell.table_error(cell.calibrate()),
            "rendered centroids + 1 px Gaussian noise (seed 0)": cell.table_error(
                cell.calibrate(noise_px=1.0, rng=np.random.default_rng(0))
            ),
        }
    finally:
        cell.close()
    renderer = ad.AssemblyRenderer()
    try:
        renderer.sample(np.random.default_rng(0))  # the GL context's start-up
        t = time.perf_counter()
        for k in range(1, 6):
            renderer.sample(np.random.default_rng(k), dd.TRAINING)
        render_s = (time.perf_counter() - t) / 5
    finally:
        renderer.close()
    result = {"calibration": rows, "render_seconds_per_image": render_s, "versions": versions()}
    lines = ["| mark pixels | mean error [mm] | max error [mm] | table points |",
             "|---|---:|---:|---:|"]  # fmt: skip
    lines += [f"| {k} | {1e3 * v['mean_m']:.3g} | {1e3 * v['max_m']:.3g} | {v['n']} |"
              for k, v in rows.items()]  # fmt: skip
    lines += ["", f"one assembly-d render (1280 x 720, image + segmentation): {render_s:.2f} s"]
    out = Path(args.out)
    write_json_atomic(result, out / "assembly_calibration.json")
    write_text_atomic(out / "assembly_calibration.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
