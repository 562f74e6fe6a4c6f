# Paper D, Table 3, second row alone: the sine MLP without residual connections (5 x 81).
experiment: ik-mlp
robot: edo
task: {fixed_joints: {3: 0.0, 5: 0.0}, cube_lo: [-0.5, -0.5, 0.0], cube_hi: [0.5, 0.5, 1.0], orientation_axis: z}
data: {n_samples: 8000, train_fraction: 0.6, seed: 0}
train: {epochs: 1500, batch_size: 256, learning_rate: 0.003, final_lr_fraction: 0.01, checkpoint_every: 100}
models:
  - {name: plain_sine, depth: 5, width: 81, residual: false, activation: sine, paper_pos_mm: 24.0, paper_rot_deg: 2.3}
seeds: [0, 1, 2]
quick: ["train.epochs=100", "train.checkpoint_every=50", "throughput_batch=20000"]
