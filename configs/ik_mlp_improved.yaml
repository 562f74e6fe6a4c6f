# Beyond the paper: a wider, deeper residual MLP trained on streamed poses (fresh poses every
# step: possible because the loss needs no joint labels). Meant for the GPU (see issue 3); the
# quick setting is a CPU smoke run. Test set: the paper's 40% split of its 8000 poses.
experiment: ik-mlp
robot: edo
task: {fixed_joints: {3: 0.0, 5: 0.0}, cube_lo: [-0.5, -0.5, 0.0], cube_hi: [0.5, 0.5, 1.0], orientation_axis: z}
data: {n_samples: 8000, train_fraction: 0.6, seed: 0}
train: {epochs: 400, batch_size: 8192, learning_rate: 0.002, final_lr_fraction: 0.01, streaming: true, steps_per_epoch: 100, checkpoint_every: 50}
models:
  - {name: residual_sine_6x256, depth: 6, width: 256, residual: true, activation: sine}
seeds: [0, 1, 2]
quick: ["train.epochs=20", "train.batch_size=512", "train.steps_per_epoch=20", "train.checkpoint_every=10"]
