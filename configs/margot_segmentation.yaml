# Paper C (MARGOT), Secs. 3.1.2-3.1.3, Table 3: U2Net salient-object segmentation of the ROI
# around a tracked part, trained here from scratch on renders: (1) generic renders, no
# augmentation, against (2) fine-tuned on generic + metallic renders with paper C's augmentation,
# and the classical Otsu baseline; simulated (see jaxgrasp/experiments/margot_segmentation.py).
experiment: margot-segmentation
robot: prbt6
camera: {width: 640, height: 480, dfov_deg: 55.0, flange_offset_m: 0.05}
side: 96
# U2NETP's form at half its widths (U2NETP: mid 16, out 64, 1.13 M parameters; see
# docs/segmentation.md for its cost on the 2-core CPU)
width: {mid: 8, out: 32}
frames: {generic_train: 400, metallic_train: 300, metallic_test: 120}
generic: {steps: 500, batch_size: 8, learning_rate: 0.003, checkpoint_every: 50}
finetune: {steps: 600, batch_size: 8, learning_rate: 0.002, checkpoint_every: 50}
post: {roi_scale: 1.4, open_px: 5, close_px: 5, blur_sigma_px: 1.5}
seeds: [0]
# --quick: a real but small run for the 2-core CPU
quick: ["frames.generic_train=8", "frames.metallic_train=8", "frames.metallic_test=4", "generic.steps=6", "generic.batch_size=4", "generic.checkpoint_every=3", "finetune.steps=6", "finetune.batch_size=4", "finetune.checkpoint_every=3"]
