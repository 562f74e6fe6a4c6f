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
chunk: 25
seeds: [0]
quick: ["attempts=[25]"]
