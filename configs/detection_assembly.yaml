# Paper D's assembly cell (jaxgrasp/sim/assembly_cell.py): its SSD (k = 4 default boxes per
# cell, 3 x 3 heads, IoU > 0.5 matching, eq. 1's loss, depthwise-separable backbone) trained from
# scratch on renders of the cell's own fixed 1280 x 720 camera (scene assembly-d: three to five
# of the five parts, the tools' handles and shanks labelled apart, seven classes; paper D's
# training images held no distractors), for the assembly pipeline
# (jaxgrasp/experiments/assembly_data.py gives the setting). The frame is squeezed to 320 x 320.
experiment: detection
paper: d
data: {scene: assembly-d, train_images: 800, test_images: 200, shifted_images: 200, seed: 0, max_boxes: 8}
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
  flip_vertical: true
  colour_jitter: true
  invert_probability: 0.25
parallel: false
confidence: 0.5
timing_images: 20
seeds: [0]
# --quick: a real but small run for the 2-core CPU (about 3 minutes)
quick: ["data.train_images=64", "data.test_images=16", "data.shifted_images=16", "train.epochs=3", "timing_images=5"]
