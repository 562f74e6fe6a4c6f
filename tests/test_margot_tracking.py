"""Paper C's Table 4 reproduction: the scoring of a tracker's run against a video's truth, the
config, and a tiny run end to end (slow)."""

import json

import numpy as np
import pytest

from jaxgrasp.experiments import margot_tracking as X
from jaxgrasp.perception.track import TrackStep
from jaxgrasp.sim.track_videos import Video


def _video():
    """Ten frames: the target at (10, 10, 20, 20), wholly hidden in frames 3-5, back (visible
    share 0.6) from frame 6."""
    visible = np.array([1, 1, 0.7, 0.0, 0.0, 0.0, 0.6, 1, 1, 1], float)
    boxes = np.tile([10, 10, 20, 20], (10, 1))
    boxes[3:6] = -1
    return Video(np.zeros((10, 4, 4, 3), np.uint8), boxes.astype(np.int32), visible)


def test_a_run_is_scored_by_hand():
    good, off = (10, 10, 20, 20), (20, 10, 20, 20)  # IoU 1 and 1/3
    steps = [TrackStep(good, "tracked")] * 3 + [TrackStep(None, "lost", True)] * 3
    steps += [TrackStep(None, "lost"), TrackStep(off, "recovered"), TrackStep(good, "tracked"),
              TrackStep(good, "tracked")]  # fmt: skip
    s = X.score_run(steps, _video(), reacquire_frames=3)
    # frames at least half visible: 0, 1, 2, 6, 7, 8, 9 with IoU 1, 1, 1, 0, 1/3, 1, 1
    assert s["mean_iou"] == pytest.approx((5 + 1 / 3) / 7)
    assert s["tracked_share"] == pytest.approx(5 / 7)
    assert s["reports_loss"] is True
    assert s["partly_hidden_iou"] == pytest.approx(0.5)  # frames 2 (0.7) and 6 (0.6): 1 and 0
    assert (s["occlusions"], s["reacquired"]) == (1, 1)  # IoU >= 0.5 at frame 8, within 3 of 6
    assert X.score_run(steps, _video(), reacquire_frames=2)["reacquired"] == 0
    # a tracker that sits on the hidden target's place never reports the loss
    stuck = [TrackStep(good, "tracked")] * 10
    s = X.score_run(stuck, _video(), reacquire_frames=3)
    assert s["reports_loss"] is False and s["reacquired"] == 1


def test_config_validation():
    with pytest.raises(ValueError, match="experiment"):
        X.Config(experiment="margot-depth")
    with pytest.raises(ValueError, match="trackers"):
        X.Config(experiment="margot-tracking", trackers=["goturn"])
    with pytest.raises(ValueError, match="n_videos"):
        X.Config(experiment="margot-tracking", n_videos=0)
    with pytest.raises(ValueError, match="reacquire_frames"):
        X.Config(experiment="margot-tracking", reacquire_frames=0)


@pytest.mark.slow  # ~60 s: a rendered video and two trackers, twice
def test_tiny_run_end_to_end_and_resume(tmp_path):
    from jaxgrasp.sim.scene import egl_available

    ok, why = egl_available()
    if not ok:
        pytest.skip(why)
    cfg = X.Config(experiment="margot-tracking", n_videos=1, n_frames=12, trackers=["kcf"])
    res = X.run(cfg, tmp_path, progress=False)
    assert set(res["table4"]) == {"kcf", "kcf+sift"}
    assert 0.0 <= res["table4"]["kcf"]["mean_iou"] <= 1.0
    log = (tmp_path / "videos.jsonl").read_text()
    again = X.run(cfg, tmp_path, progress=False)  # resumes from the log: nothing re-rendered
    assert (tmp_path / "videos.jsonl").read_text() == log
    assert again["table4"]["kcf"]["mean_iou"] == res["table4"]["kcf"]["mean_iou"]
    assert json.loads((tmp_path / "results.json").read_text())["reproduction"] == "margot-tracking"
