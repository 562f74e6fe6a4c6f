"""The assembly-handover reproduction (paper D end to end): its config's checks, the report's
statistics on records whose answers are counted by hand, and a tiny run end to end (slow)."""

import json

import numpy as np
import pytest

from jaxgrasp import config as config_lib
from jaxgrasp.experiments import CONFIG_DIR
from jaxgrasp.experiments import assembly_handover as ah
from jaxgrasp.experiments import assembly_handover_report as rep

CONFIG = str(CONFIG_DIR / "assembly_handover.yaml")


def test_config_and_bad_input_are_named():
    cfg = config_lib.load(CONFIG, ah.Config)
    assert cfg.requests >= 300 and cfg.refine_steps >= 1
    quick = config_lib.load(CONFIG, ah.Config, list(cfg.quick))
    assert ah.ik_config(quick).train.epochs < ah.ik_config(cfg).train.epochs
    assert ah.detector_config(quick).data.train_images < ah.detector_config(cfg).data.train_images
    # the cell's MLP: paper D's task and network on the cell's side of the cube
    ik = ah.ik_config(cfg)
    assert ik.task.fixed_joints == {3: 0.0, 5: 0.0} and ik.task.cube_lo[0] == -0.1
    for override, match in (("parts=[0, 2]", "parts"), ("distractors=[2, 4]", "distractors"),
                            ("requests=0", "requests"), ("experiment=detection", "experiment"),
                            ("detector.score_threshold=1.5", "score_threshold"),
                            ("detector.kind=yolo", "detector.kind"),
                            ("height_bins_m=[0.1, 0.05]", "height_bins_m")):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            config_lib.load(CONFIG, ah.Config, [override])
    with pytest.raises(ValueError, match="ik.model"):
        ah.ik_config(config_lib.load(CONFIG, ah.Config, ["ik.model=nope"]))
    with pytest.raises(ValueError, match="assembly scene"):
        ah.detector_config(config_lib.load(CONFIG, ah.Config,
                                           ["detector.overrides=[data.scene=tray]"]))  # fmt: skip
    with pytest.raises(ValueError, match="choice"):
        config_lib.load(CONFIG, ah.Config, ["choice.separation_tolerance=1.5"])


def _outcome(found, right, lifted, handed, tcp_mm, frames=()):
    return {"found": found, "right_part": right, "distractor_taken": found and not right,
            "chosen_objects": [], "grasp_error_m": 0.002, "tcp_pos_err_m": tcp_mm * 1e-3,
            "tcp_rot_err_rad": 0.01, "tcp_true_err_m": 0.003, "executed": found and right,
            "lifted": lifted, "handed_over": handed,
            "descent": [list(f) for f in frames]}  # fmt: skip


def test_report_statistics_match_hand_counts():
    cfg = config_lib.load(CONFIG, ah.Config)
    recs = [
        {"part": "belt",
         "mlp": _outcome(True, True, True, False, 10.0, [(0.12, 1, 1), (0.03, 1, 0)]),
         "refined": _outcome(True, True, True, True, 0.001, [(0.1, 1, 1), (0.04, 0, 0)])},
        {"part": "sheave", "mlp": _outcome(False, False, False, False, np.nan),
         "refined": _outcome(False, False, False, False, np.nan)},
        {"part": "belt", "mlp": _outcome(True, True, True, True, 20.0, [(0.06, 1, 1)]),
         "refined": _outcome(True, True, True, True, 0.003, [(0.06, 1, 1)])},
    ]  # fmt: skip
    s = rep.summarise(cfg, recs)
    assert s["right_part"]["k"] == 2 and s["not_found"]["k"] == 1 and s["distractor_taken"] == 0
    assert s["mlp"]["handover"]["k"] == 1 and s["refined"]["handover"]["k"] == 2
    assert s["refined"]["handover"]["n"] == 3
    np.testing.assert_allclose(s["mlp"]["tcp_pos_err_m"]["mean"], 0.015)  # NaN left out
    assert s["per_part"]["belt"] == {"requests": 2, "right_part": 2, "mlp_lifted": 2,
                                     "mlp_handed_over": 1, "refined_lifted": 2,
                                     "refined_handed_over": 2}  # fmt: skip
    bins = {(b["lo_m"], b["hi_m"]): b for b in s["descent"]}
    assert bins[(0.02, 0.05)]["frames"] == 2 and bins[(0.02, 0.05)]["found"] == 0.5
    assert bins[(0.02, 0.05)]["right_part"] == 0.0 and bins[(0.05, 0.08)]["frames"] == 2
    assert bins[(0.11, 0.14)]["frames"] == 1
    lo, hi = s["refined"]["handover"]["ci95"]
    assert lo < 2 / 3 < hi
    rows, _ = rep.rows(cfg, recs)
    byname = {r["metric"]: r["ours"] for r in rows}
    assert byname["MLP alone: handover success"] == pytest.approx(1 / 3)
    assert byname["MLP alone: TCP position error at the grasp (IK), mean"] == pytest.approx(15.0)


@pytest.mark.slow  # ~3 min: renders, an SSD and an IK MLP trained briefly, two requests twice
def test_a_tiny_run_end_to_end_and_its_resume(tmp_path):
    """Two requests on a briefly trained SSD and MLP: the records, the report and its figures;
    a rerun reads every stage back (no request served again)."""
    cfg = config_lib.load(CONFIG, ah.Config, [
        "requests=2", "descent_frames=2",
        "detector.overrides=[data.train_images=8, data.test_images=4, data.shifted_images=4, "
        "train.batch_size=8, train.epochs=1, timing_images=1]",
        "ik.overrides=['task.cube_lo=[-0.1,-0.55,0.0]', 'task.cube_hi=[0.6,0.55,0.5]', "
        "train.epochs=20, train.checkpoint_every=10]",
    ])  # fmt: skip
    result = ah.run(cfg, tmp_path, progress=False)
    lines = (tmp_path / "requests.jsonl").read_text().splitlines()
    assert len(lines) == 2
    first = json.loads(lines[0])
    from jaxgrasp.sim.assembly_cell import AssemblyCell

    cell = AssemblyCell()
    poses, part = ah.layout(cfg, cell, 0)
    cell.close()
    assert first["part"] == part and set(first["poses"]) == set(poses)
    for v in ah.VARIANTS:
        assert set(first[v]) >= {"found", "right_part", "handed_over", "descent"}
    names = {r["metric"] for r in result["rows"]}
    assert "MLP + refinement: handover success" in names and "requests" in names
    for f in ("handover_success.png", "tcp_error.png", "detection_vs_height.png"):
        assert (tmp_path / f).stat().st_size > 1000
    assert json.loads((tmp_path / "results.json").read_text())["summary"]["requests"] == 2
    before = (tmp_path / "requests.jsonl").stat().st_mtime_ns
    again = ah.run(cfg, tmp_path, progress=False)
    assert (tmp_path / "requests.jsonl").stat().st_mtime_ns == before
    assert json.dumps(again["summary"]) == json.dumps(result["summary"])  # NaN-safe
