"""Paper C's OpenCV trackers behind one interface, loss detection, SIFT re-acquisition."""

import cv2
import numpy as np
import pytest

from jaxgrasp.perception import track as T

rng = np.random.default_rng(0)
BG = np.clip((cv2.GaussianBlur(rng.uniform(0, 255, (240, 320, 3)).astype(np.float32), (0, 0), 3)
              - 128) * 0.5 + 128, 0, 255).astype(np.uint8)  # fmt: skip
PATCH = np.clip(cv2.GaussianBlur(rng.uniform(0, 255, (40, 50, 3)).astype(np.float32), (0, 0), 1.5)
                * 2.2 - 150, 0, 255).astype(np.uint8)  # fmt: skip


def frame(x, y, patch=PATCH):
    f = BG.copy()
    f[y : y + patch.shape[0], x : x + patch.shape[1]] = patch
    return f


def test_box_iou_on_hand_cases():
    assert T.box_iou((0, 0, 10, 10), (0, 0, 10, 10)) == 1.0
    assert T.box_iou((0, 0, 10, 10), (5, 0, 10, 10)) == pytest.approx(50 / 150)
    assert T.box_iou((0, 0, 10, 10), (20, 20, 5, 5)) == 0.0
    assert T.box_iou(None, (0, 0, 1, 1)) == 0.0


@pytest.mark.parametrize("name", T.TRACKERS)
def test_each_tracker_follows_a_translated_patch(name):
    tr = T.Tracker(name, sift_recovery=False, min_similarity=None)
    tr.init(frame(60, 70), (60, 70, 50, 40))
    ious = []
    for k in range(1, 16):  # 1.5 px right, 1 px down per frame
        x, y = 60 + int(1.5 * k), 70 + k
        step = tr.update(frame(x, y))
        ious.append(T.box_iou(step.box, (x, y, 50, 40)))
    assert np.mean(ious[-5:]) > 0.5, ious


def test_sift_finds_a_moved_template_and_not_an_absent_one():
    rec = T.SiftRecovery(PATCH)
    assert rec.usable
    box = rec.find(frame(230, 150))
    assert box is not None and T.box_iou(box, (230, 150, 50, 40)) > 0.8
    assert rec.find(BG) is None


def test_a_hidden_target_is_lost_then_recovered_by_sift():
    tr = T.Tracker("csrt")
    tr.init(frame(60, 70), (60, 70, 50, 40))
    assert tr.update(frame(62, 71)).state == "tracked"
    hidden = [tr.update(BG) for _ in range(3)]  # the target gone: lost, and stays lost
    assert hidden[-1].state == "lost" and hidden[-1].box is None
    back = tr.update(frame(200, 140))  # it reappears elsewhere
    assert back.state == "recovered" and T.box_iou(back.box, (200, 140, 50, 40)) > 0.7
    assert tr.update(frame(201, 141)).state == "tracked"
    # without SIFT it stays lost
    tr = T.Tracker("csrt", sift_recovery=False)
    tr.init(frame(60, 70), (60, 70, 50, 40))
    for _ in range(3):
        tr.update(BG)
    assert tr.update(frame(200, 140)).state == "lost"


def test_bad_input_is_refused_by_name():
    with pytest.raises(ValueError, match="name must be one of"):
        T.Tracker("goturn")
    tr = T.Tracker("kcf")
    with pytest.raises(ValueError, match="init"):
        tr.update(BG)
    with pytest.raises(ValueError, match="box"):
        tr.init(BG, (300, 200, 50, 40))  # outside the image
    with pytest.raises(ValueError, match="box"):
        tr.init(BG, (10, 10, 2, 2))  # too small
    with pytest.raises(ValueError, match="frame"):
        tr.init(np.zeros((0, 0, 3), np.uint8), (0, 0, 5, 5))
    with pytest.raises(ValueError, match="min_similarity"):
        T.Tracker("kcf", min_similarity=2.0)
    with pytest.raises(ValueError, match="template"):
        T.SiftRecovery(np.zeros((4, 4), np.uint8))


@pytest.mark.slow  # ~30 s of software rendering (metallic reflections) on 2 cores
def test_rendered_video_boxes_and_occlusion():
    """A short rendered approach: the target's box holds its projected centre, the plate's pass
    hides it (visible share < 0.5 mid-pass, 1 outside), a bad spec is refused by name."""
    import mujoco

    import jaxgrasp as jg
    from jaxgrasp.sim import scene as S
    from jaxgrasp.sim import track_videos as TV

    ok, why = S.egl_available()
    if not ok:
        pytest.skip(why)
    with pytest.raises(ValueError, match="occluder_frames"):
        TV.VideoSpec(occluder_frames=(5, 3))
    chain = jg.robots.load("prbt6")
    cam = jg.perception.PinholeCamera.from_dfov(640, 480, 55.0)
    T_fc = np.eye(4)
    T_fc[2, 3] = 0.05
    table = S.Table((0.42, 0.0), (0.45, 0.6), -0.4)
    xml = S.build_scene(chain, TV.tracking_scene(chain, cam, T_fc, table), camera=cam,
                        T_flange_cam=T_fc, table=table)  # fmt: skip
    spec = TV.VideoSpec(n_frames=5, occluder_frames=(1, 3), slide_m=0.04)
    with S.EyeInHandCamera(mujoco.MjModel.from_xml_string(xml), cam) as r:
        v = TV.render_video(r, chain, T_fc, table, spec)
        q0 = S.q_for_camera_pose(chain, S.look_down_pose(table.center, table.height + 0.5), T_fc)
    assert v.frames.shape == (5, 480, 640, 3) and v.frames.dtype == np.uint8
    assert v.visible[0] == 1.0 and v.visible[4] == 1.0 and v.visible[2] < 0.5
    T_cam_base = np.linalg.inv(S.camera_pose(chain, q0, T_fc))
    top = np.array([table.center[0] - 0.02, table.center[1], table.height + 0.024])
    u, w = cam.project(T_cam_base[:3, :3] @ top + T_cam_base[:3, 3])
    x, y, bw, bh = v.boxes[0]
    assert x <= u <= x + bw and y <= w <= y + bh
