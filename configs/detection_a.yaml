# Paper A, Table 4: the YOLOv3-style detector (two heads, strides 16 and 8, on SqueezeNet fire
# modules) at paper A's 227 x 227 input, ten classes, eq. 15-16's class-balanced cross entropy,
# trained from scratch with SGDM, Adam and RMSProp (paper A: lr 0.001, batch 16, 30 epochs), and
# the parallel variant (one detector per class). Simulated: renders of the tray with colours
# drawn independently of the class (jaxgrasp/experiments/detection.py gives the setting).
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
train:
  epochs: 30
  batch_size: 16
  learning_rate: 0.001
  optimisers: [sgdm, adam, rmsprop]
  checkpoint_every: 5
parallel: true
confidence: 0.85
timing_images: 20
seeds: [0]
# --quick: a real but small run for the 2-core CPU (about 3 minutes)
quick: ["data.train_images=64", "data.test_images=16", "data.shifted_images=16", "train.epochs=3", "train.optimisers=[adam]", "parallel=false", "timing_images=5"]
