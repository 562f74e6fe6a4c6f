# Paper A's eye-in-hand localisation scene (Table 5): a YOLOv2-style grid detector (paper B's
# form, 14 x 14 at 224 px) for the five targets of eye_in_hand_localization.yaml, trained from
# scratch on renders of that tray with colours drawn independently of the class, for
# `jaxgrasp reproduce eye-in-hand-localization --set detector=OUT/detectors/adam` in place of
# the classical segmentation (jaxgrasp/experiments/eye_in_hand_data.py gives the setting).
experiment: detection
paper: a
data: {scene: eye-in-hand, train_images: 800, test_images: 200, shifted_images: 200, seed: 0, max_boxes: 4}
model:
  kind: yolo
  backbone: squeezenet
  width: 16
  image_side: 224
  head_strides: [16]
  anchors_per_cell: 1
  class_balanced: false
train:
  epochs: 40
  batch_size: 16
  learning_rate: 0.001
  optimisers: [adam]
  checkpoint_every: 5
  schedule: cosine
  flip_vertical: true
  colour_jitter: true
  invert_probability: 0.25
  ground_relight: 0.5
parallel: false
confidence: 0.5
timing_images: 20
seeds: [0]
# --quick: a real but small run for the 2-core CPU (about 3 minutes)
quick: ["data.train_images=64", "data.test_images=16", "data.shifted_images=16", "train.epochs=3", "timing_images=5"]
