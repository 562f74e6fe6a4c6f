# Paper D: SSD (k = 4 default boxes per cell, 3 x 3 heads predicting [dcx, dcy, dw, dh, c1..cN],
# IoU > 0.5 matching, eq. 1's loss) on a MobileNet-style depthwise-separable backbone, trained
# from scratch (paper D: COCO-pretrained, which no offline weights can give) on renders of the
# five assembly parts and tools beside the e.DO, tool handles and shanks labelled apart as paper
# D labels them (seven classes); 320 x 320 input (paper D: 640 x 640 from a crop of 1280 x 720).
experiment: detection
paper: d
data: {scene: parts-d, train_images: 800, test_images: 200, shifted_images: 200, seed: 0, max_boxes: 8}
model:
  kind: ssd
  width: 16
  image_side: 320
  anchors_per_cell: 4
train:
  epochs: 40
  batch_size: 16
  learning_rate: 0.001
  optimisers: [adam]
  checkpoint_every: 5
  schedule: cosine
  flip_vertical: true  # an overhead view: any yaw is as likely
  colour_jitter: true
  invert_probability: 0.25
parallel: false
confidence: 0.5
timing_images: 20
seeds: [0]
# --quick: a real but small run for the 2-core CPU (about 3 minutes)
quick: ["data.train_images=64", "data.test_images=16", "data.shifted_images=16", "train.epochs=3", "timing_images=5"]
