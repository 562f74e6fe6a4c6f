# Paper A, Table 4: the YOLOv3-style detector (two heads, strides 16 and 8, on SqueezeNet fire
# modules) at paper A's 227 x 227 input, ten classes, eq. 15-16's class-balanced cross entropy,
# trained from scratch with SGDM, Adam and RMSProp (paper A: lr 0.001, batch 16, 30 epochs), and
# the parallel variant (one detector per class). Simulated: renders of the tray with colours
# drawn independently of the class (jaxgrasp/experiments/detection.py gives the setting).
# Paper A's lr, batch and epochs; on top, because the renders randomise what real images do not
# and no pretrained features are reachable: paper B's recipe (cosine schedule, flips, colour
# jitter, inversion), ground relighting and YOLOv5's anchor-ratio assignment (docs/detection.md
# gives each one's effect). Adam first: the parallel detectors use the first optimiser.
experiment: detection
paper: a
data: {scene: tray, train_images: 800, test_images: 200, shifted_images: 200, seed: 0, max_boxes: 16}
model:
  kind: yolo
  backbone: squeezenet
  width: 16
  image_side: 227
  head_strides: [16, 8]
  anchors_per_cell: 3
  class_balanced: true
  match_ratio: 4.0
train:
  epochs: 30
  batch_size: 16
  learning_rate: 0.001
  optimisers: [adam, sgdm, rmsprop]
  checkpoint_every: 5
  schedule: cosine
  flip_vertical: true
  colour_jitter: true
  invert_probability: 0.25
  ground_relight: 0.5
parallel: true
confidence: 0.85
timing_images: 20
seeds: [0]
# --quick: a real but small run for the 2-core CPU (about 3 minutes)
quick: ["data.train_images=64", "data.test_images=16", "data.shifted_images=16", "train.epochs=3", "train.optimisers=[adam]", "parallel=false", "timing_images=5"]
