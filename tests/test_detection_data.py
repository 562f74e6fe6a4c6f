"""Rendered detection datasets: annotations from the segmentation, colours drawn independently of
the class, a COCO file that validates, reproducible from the seed."""

import colorsys

import mujoco
import numpy as np
import pytest

from jaxgrasp.perception import coco
from jaxgrasp.sim import detection_data as dd
from jaxgrasp.sim.clutter_objects import CLASS_NAMES, CLASSES
from jaxgrasp.sim.scene import egl_available

EGL_OK, EGL_WHY = egl_available()
needs_egl = pytest.mark.skipif(not EGL_OK, reason=f"no offscreen OpenGL (EGL) here: {EGL_WHY}")


@needs_egl
def test_samples_annotations_and_colours():
    r = dd.TrayRenderer()
    try:
        rng = np.random.default_rng(3)
        rgb, anns = r.sample(rng)
        m = r.cell.model
        # each object's colour is its own draw, not its class's hue
        for i in r.cell.active:
            mat = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_MATERIAL, f"obj{i}_mat")
            assert not np.allclose(m.mat_rgba[mat, :3], CLASSES[CLASS_NAMES[i]].rgba[:3])
        again, anns_again = dd.TrayRenderer().sample(np.random.default_rng(3))
    finally:
        r.close()
    assert rgb.shape == (480, 640, 3) and rgb.dtype == np.uint8
    assert len(anns) >= 2
    for a in anns:
        ys, xs = np.nonzero(a["mask"])
        assert a["bbox"] == [xs.min(), ys.min(), xs.max() + 1 - xs.min(), ys.max() + 1 - ys.min()]
        assert a["area"] == a["mask"].sum() and a["category"] in CLASS_NAMES
    # masks of different objects never share a pixel
    assert np.sum([a["mask"] for a in anns], axis=0).max() == 1
    np.testing.assert_array_equal(rgb, again)  # the seed fixes the image
    # and the rendered pixels wear the drawn colour: MuJoCo multiplies a texture's colour by
    # its material's, so a texture keeping the class colour would pull every hue towards it
    checked = 0
    for a in anns:
        i = CLASS_NAMES.index(a["category"])
        h, s, _ = colorsys.rgb_to_hsv(*r.cell.model.material(f"obj{i}_mat").rgba[:3])
        if s > 0.4 and a["area"] > 500:
            seen = colorsys.rgb_to_hsv(*(np.median(rgb[a["mask"]], 0) / 255))[0]
            assert abs((seen - h + 0.5) % 1 - 0.5) * 360 < 12, a["category"]
            checked += 1
    assert checked >= 1
    assert [a["bbox"] for a in anns] == [a["bbox"] for a in anns_again]


def test_shifted_ranges_lie_outside_the_training_ones():
    t, s = dd.TRAINING, dd.SHIFTED
    for name in ("hue_deg", "tray_grey", "light_scale", "noise_std", "blur_sigma_px"):
        (a0, a1), (b0, b1) = getattr(t, name), getattr(s, name)
        assert a1 <= b0 or b1 <= a0, name


@needs_egl
def test_a_written_dataset_is_valid_coco(tmp_path):
    path = dd.write_dataset(tmp_path / "d", 2, seed=5, progress=False)
    data = coco.load_dataset(path)
    assert len(data["images"]) == 2 and data["annotations"]
    assert [c["name"] for c in data["categories"]] == list(CLASS_NAMES)
    assert all((tmp_path / "d" / im["file_name"]).is_file() for im in data["images"])
    with pytest.raises(ValueError, match="n_images"):
        dd.write_dataset(tmp_path / "e", 0, seed=0)
    with pytest.raises(ValueError, match="workers"):
        dd.write_dataset(tmp_path / "e", 1, seed=0, workers=0)


@needs_egl
def test_a_dataset_does_not_depend_on_the_number_of_workers(tmp_path):
    one = dd.write_dataset(tmp_path / "one", 3, seed=4, scene="table-b", progress=False)
    two = dd.write_dataset(tmp_path / "two", 3, seed=4, scene="table-b", progress=False,
                           workers=2)  # fmt: skip
    assert coco.load_dataset(one) == coco.load_dataset(two)
    for k in range(3):
        a, b = (p.parent / f"images/{k:05d}.png" for p in (one, two))
        assert a.read_bytes() == b.read_bytes()


@needs_egl
def test_a_cell_with_its_colours_in_its_textures_is_not_repainted():
    from jaxgrasp.sim.clutter import ClutterCell

    cell = ClutterCell()
    try:
        cell.reset(np.random.default_rng(0), 3)
        with pytest.raises(ValueError, match="paintable"):
            dd.recolour_objects(cell, np.random.default_rng(0))
    finally:
        cell.close()


@needs_egl
def test_the_eye_in_hand_scene_annotates_its_painted_targets():
    from jaxgrasp.experiments import eye_in_hand_data  # noqa: F401 (registers the scene)

    r = dd.SCENES["eye-in-hand"]()
    try:
        assert r.class_names == dd.scene_class_names("eye-in-hand")
        rgb, anns = r.sample(np.random.default_rng(1))
        assert rgb.shape == (480, 640, 3) and 1 <= len(anns) <= 3
        m = r.model
        for a in anns:
            assert a["category"] in r.class_names and a["area"] == a["mask"].sum() >= 40
            o = r.objects[r.class_names.index(a["category"])]
            assert not np.allclose(m.material(f"{o.name}_mat").rgba[:3], o.rgba[:3])
    finally:
        r.close()
