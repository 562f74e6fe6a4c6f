# Paper B, Sec. 4.2.3: GraspNet (4 conv of 8, 8, 16, 16 filters 5 x 5 stride 2, global average
# pooling, two dense layers; Q and (O1, O2), eq. 4-1), trained here from scratch from
# demonstrations (5 demonstrators x 20 grasps per object) and from MJX trial outcomes, against
# the analytic scorer and a GG-CNN-style dense network; top-1 success in MJX trials. Simulated
# (see jaxgrasp/experiments/lfd_graspnet.py). The physics is grasp-quality's (friction 0.5,
# noise 3 mm / 3 deg), where grasps can fail; the triangle and the irregular prism are shapes
# the demonstrations never show.
experiment: lfd-graspnet
objects:
  - {name: cylinder, shape: cylinder, size: [0.025, 0.04], demonstrated: true}
  - {name: rectangle, shape: box, size: [0.05, 0.02, 0.015], demonstrated: true}
  - {name: round, shape: cylinder, size: [0.035, 0.012], demonstrated: true}
  - {name: square, shape: box, size: [0.03, 0.03, 0.015], demonstrated: true}
  - {name: triangle, shape: prism, size: [0.035, 0.015], sides: 3}
  - {name: irregular, shape: prism, size: [0.04, 0.015], vertices: [[-0.03, -0.02], [0.025, -0.025], [0.035, 0.015], [-0.005, 0.03], [-0.035, 0.005]]}
# top views 2 mm / px; GraspNet reads 64 px crops centred on 3 x 3 candidates 8 mm apart,
# GG-CNN the central 96 px
view: {side_px: 128, metres_per_px: 0.002, crop_px: 64, ggcnn_px: 96, candidate_grid: 3, candidate_spacing_m: 0.008}
# paper B: 5 demonstrators x 20 grasps per object; two crops moved 16-30 mm off each (Q = 0)
demos: {per_demonstrator: 20, negatives: 2, negative_offset_m: [0.016, 0.03]}
trials: {poses: 40, centres: 3, angles: 6, offset_m: 0.016}
attempts: 100
workspace_half_extent_m: 0.1
noise: {position_m: 0.003, yaw_deg: 3.0}
scorer: {mu: 0.5, pad_length: 0.024, n_samples: 96}
gripper: {max_opening: 0.10, finger_kp: 300.0, friction: 0.6}
friction: 0.5
graspnet_demos: {steps: 2000, batch_size: 64, learning_rate: 0.002, angle_weight: 1.0, group: klein, checkpoint_every: 500}
graspnet_trials: {steps: 2000, batch_size: 64, learning_rate: 0.002, angle_weight: 1.0, group: dihedral, checkpoint_every: 500}
ggcnn_trials: {steps: 1500, batch_size: 16, learning_rate: 0.001, angle_weight: 1.0, group: dihedral, checkpoint_every: 500}
chunk: 64
seeds: [0]
# --quick: a real but small run for the 2-core CPU (two objects, few trials, short training)
quick: ["objects=[{name: rectangle, shape: box, size: [0.05, 0.02, 0.015], demonstrated: true}, {name: triangle, shape: prism, size: [0.035, 0.015], sides: 3}]", "demos.per_demonstrator=4", "trials.poses=4", "trials.centres=2", "trials.angles=4", "attempts=8", "chunk=32", "graspnet_demos.steps=150", "graspnet_trials.steps=150", "ggcnn_trials.steps=60", "graspnet_demos.checkpoint_every=50", "graspnet_trials.checkpoint_every=50", "ggcnn_trials.checkpoint_every=30"]
