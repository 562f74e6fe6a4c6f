# Paper D, Table 3 and Fig. 10: the self-supervised IK MLP, residual + sine (5 x 81) and the same
# without residual connections, on the e.DO with the 132 mm TCP, q4 = 0 and q6 fixed (= 0), the
# approach (z) axis as the orientation vector, 8000 poses in a 1 m cube, 60 / 40 split.
experiment: ik-mlp
robot: edo
task:
  fixed_joints: {3: 0.0, 5: 0.0}
  cube_lo: [-0.5, -0.5, 0.0]
  cube_hi: [0.5, 0.5, 1.0]
  orientation_axis: z
data: {n_samples: 8000, train_fraction: 0.6, seed: 0}
train:
  epochs: 1500
  batch_size: 256
  learning_rate: 0.003
  final_lr_fraction: 0.01
  streaming: false
  checkpoint_every: 100
models:
  - {name: residual_sine, depth: 5, width: 81, residual: true, activation: sine, paper_pos_mm: 10.0, paper_rot_deg: 2.1}
  - {name: plain_sine, depth: 5, width: 81, residual: false, activation: sine, paper_pos_mm: 24.0, paper_rot_deg: 2.3}
seeds: [0, 1, 2]
refine_steps: [1, 2, 3, 5]
# --quick: a real but small run for the 2-core CPU (under 3 minutes)
quick: ["train.epochs=100", "train.checkpoint_every=50", "throughput_batch=20000"]
