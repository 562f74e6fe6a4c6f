# Paper B: the YOLOv2-style grid detector, one head S x S x (B * 5 + C) with B = 1 and C = 4 (a
# 14 x 14 grid at 224 x 224), on SqueezeNet fire modules (paper B: GoogLeNet's inception_4e,
# which no offline weights can give), trained from scratch on renders of paper B's table:
# cylinder, rectangle, round and square under an overhead camera, colours drawn independently of
# the class (jaxgrasp/experiments/detection.py gives the setting).
experiment: detection
paper: b
data: {scene: table-b, train_images: 1200, test_images: 200, shifted_images: 200, seed: 0, max_boxes: 8}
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
  flip_vertical: true  # an overhead view: any yaw is as likely
  colour_jitter: true  # paper B augments its images (20 -> 100 per class)
  invert_probability: 0.25
parallel: false
confidence: 0.5
timing_images: 20
seeds: [0]
# --quick: a real but small run for the 2-core CPU (about 3 minutes)
quick: ["data.train_images=64", "data.test_images=16", "data.shifted_images=16", "train.epochs=3", "timing_images=5"]
