# Paper B, Table 5.4: grasp success per object, 25 attempts each (and 1000 with 95% intervals),
# simulated (MJX; see jaxgrasp/experiments/lfd_grasp.py). Paper B's objects lie flat on the
# table; as primitives: an upright cylinder, a rectangular block, a round disk, a square block.
experiment: lfd-grasp
objects:
  - {name: cylinder, shape: cylinder, size: [0.025, 0.04], paper_success: 1.00}
  - {name: rectangle, shape: box, size: [0.05, 0.02, 0.015], paper_success: 0.92}
  - {name: round, shape: cylinder, size: [0.035, 0.012], paper_success: 1.00}
  - {name: square, shape: box, size: [0.03, 0.03, 0.015], paper_success: 0.96}
attempts: [25, 1000]
workspace_half_extent_m: 0.1
noise: {position_m: 0.0013, yaw_deg: 0.35}
scorer: {mu: 0.8, pad_length: 0.024, n_samples: 96}
gripper: {max_opening: 0.10, finger_kp: 300.0, friction: 1.0}
friction: 0.8
# paper B's GraspNet beside the scorer on the same attempts, trained in the run from scratch on
# 5 demonstrators x 20 demonstrated grasps per object (see configs/lfd_graspnet.yaml)
graspnet:
  enabled: true
  view: {side_px: 128, metres_per_px: 0.002, crop_px: 64, ggcnn_px: 96, candidate_grid: 3, candidate_spacing_m: 0.008}
  demos: {per_demonstrator: 20, negatives: 2, negative_offset_m: [0.016, 0.03]}
  train: {steps: 2000, batch_size: 64, learning_rate: 0.002, angle_weight: 1.0, group: klein, checkpoint_every: 500}
chunk: 25
seeds: [0]
quick: ["attempts=[25]", "graspnet.demos.per_demonstrator=5", "graspnet.train.steps=300"]
