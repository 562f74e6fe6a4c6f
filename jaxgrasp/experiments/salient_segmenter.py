"""The trained salient-object segmenter on frames (paper C, Secs. 3.1.2-3.1.3):
``SalientSegmenter`` runs a ``U2Net`` on the square region of interest around a tracker's box
and post-processes its map as paper C does (Otsu threshold, opening and closing, Gaussian blur);
``save`` / ``load`` keep it in a folder (JSON + flax msgpack). Training is
``jaxgrasp.learning.salient``.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import NamedTuple

import cv2
import jax
import jax.numpy as jnp
import numpy as np

from jaxgrasp.learning import u2net
from jaxgrasp.perception import checks, segment


class SalientMask(NamedTuple):
    """One segmentation: mask (H, W) bool in the frame; roi (x0, y0, side) [px]; probability
    (S, S) float32 in [0, 1], the network's output on the resized ROI."""

    mask: np.ndarray
    roi: tuple
    probability: np.ndarray


@dataclasses.dataclass(frozen=True)
class PostProcess:
    """Paper C's mask post-processing after the network (``segment.clean_mask``'s sizes [px])
    and the ROI's size relative to the tracker's box."""

    roi_scale: float = 1.4
    open_px: int = 5
    close_px: int = 5
    blur_sigma_px: float = 1.5


class SalientSegmenter:
    """A trained U2Net on the square ROI around a box: ``segment(rgb, box)``.

    Args:
      model: the ``U2Net`` (its widths).
      variables: its trained variables (params and batch_stats).
      side: the network's input side S [px] (a multiple of 32).
      post: the post-processing.
    """

    def __init__(
        self, model: u2net.U2Net, variables: dict, side: int, post: PostProcess = PostProcess()
    ):
        if int(side) % 32 or int(side) < 32:
            raise ValueError(f"side must be a positive multiple of 32, got {side}")
        self.model, self.variables, self.side, self.post = model, variables, int(side), post
        self._forward = jax.jit(
            lambda v, x: jax.nn.sigmoid(model.apply(v, x.astype(jnp.float32) / 255.0)[0])
        )

    def probabilities(self, crops: np.ndarray) -> np.ndarray:
        """crops (B, S, S, 3) uint8 -> (B, S, S) float32 salient probabilities."""
        c = np.asarray(crops)
        if c.ndim != 4 or c.shape[1:] != (self.side, self.side, 3) or c.dtype != np.uint8:
            raise ValueError(
                f"crops must be uint8 (B, {self.side}, {self.side}, 3), got {c.dtype} {c.shape}"
            )
        return np.asarray(self._forward(self.variables, jnp.asarray(c)))

    def segment(self, rgb: np.ndarray, box) -> SalientMask:
        """The salient object in the square ROI around ``box`` (x, y, w, h) [px] of ``rgb``
        (H, W, 3) uint8, the frame after paper C's preprocessing (``perception.clahe``): the
        network on the ROI resized to S, its map resized back, Otsu threshold, opening +
        closing, blur (paper C); empty where the map has no pixel above 0.5."""
        img = checks.image(rgb, "rgb", channels=(3,))
        H, W = img.shape[:2]
        x0, y0, s = segment.square_roi(box, (W, H), scale=self.post.roi_scale)
        crop = cv2.resize(
            img[y0 : y0 + s, x0 : x0 + s], (self.side, self.side), interpolation=cv2.INTER_AREA
        )
        prob = self.probabilities(crop[None])[0]
        mask = np.zeros((H, W), bool)
        if prob.max() > 0.5:
            p8 = cv2.resize(prob, (s, s), interpolation=cv2.INTER_LINEAR)
            p8 = np.clip(255 * p8, 0, 255).astype(np.uint8)
            m = segment.otsu_mask(p8)
            m = segment.clean_mask(
                m,
                open_px=self.post.open_px,
                close_px=self.post.close_px,
                blur_sigma_px=self.post.blur_sigma_px,
            )
            mask[y0 : y0 + s, x0 : x0 + s] = m > 0
        return SalientMask(mask, (x0, y0, s), prob)


def save(folder: str | Path, segmenter: SalientSegmenter) -> Path:
    """Writes ``segmenter.json`` (widths, side, post-processing) and ``variables.msgpack``
    (flax's msgpack: arrays only, no pickle) into ``folder``, each atomically; returns it."""
    from flax import serialization

    from jaxgrasp import io

    folder = Path(folder)
    desc = {
        "kind": "u2net",
        "mid": segmenter.model.mid,
        "out": segmenter.model.out,
        "side": segmenter.side,
        "post": dataclasses.asdict(segmenter.post),
    }
    with io.atomic_path(folder / "variables.msgpack") as tmp:
        tmp.write_bytes(serialization.msgpack_serialize(jax.device_get(segmenter.variables)))
    io.write_json_atomic(desc, folder / "segmenter.json")
    return folder


def load(folder: str | Path) -> SalientSegmenter:
    """The segmenter ``save`` wrote into ``folder``; ValueError naming what is missing, corrupt
    or does not fit the described network."""
    from flax import serialization

    folder = Path(folder)
    try:
        desc = json.loads((folder / "segmenter.json").read_text())
        blob = (folder / "variables.msgpack").read_bytes()
    except (OSError, ValueError) as e:
        raise ValueError(f"{folder}: not a saved segmenter ({e})") from None
    if not isinstance(desc, dict) or desc.get("kind") != "u2net":
        raise ValueError(f"{folder}/segmenter.json: kind must be 'u2net'")
    try:
        model = u2net.U2Net(mid=int(desc["mid"]), out=int(desc["out"]))
        side = int(desc["side"])
        post = PostProcess(**desc.get("post", {}))
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{folder}/segmenter.json: bad field ({e})") from None
    like = jax.eval_shape(model.init, jax.random.key(0), jnp.zeros((1, side, side, 3)))
    try:
        variables = serialization.msgpack_restore(blob)
    except Exception as e:  # msgpack raises several types for corrupt bytes
        raise ValueError(f"{folder}/variables.msgpack: unreadable ({e})") from None
    want = jax.tree.map(lambda a: (a.shape, str(a.dtype)), like)
    try:
        got = jax.tree.map(lambda a: (np.shape(a), str(np.asarray(a).dtype)), variables)
    except TypeError:
        got = None
    if got != want:
        raise ValueError(f"{folder}/variables.msgpack: variables do not fit the described network")
    return SalientSegmenter(model, jax.tree.map(jnp.asarray, variables), side, post)
