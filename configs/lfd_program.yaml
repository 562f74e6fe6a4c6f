# Paper B end to end: held-out rendered demonstrations -> recognised primitives (frame CNN +
# temporal convolution, grammar decoding) -> a robot program in the user frame -> the FANUC
# M-10iA picks (GraspNet's grasp) and places in MuJoCo; success within 10 mm / 10 deg of the
# demonstrated place pose. Simulated (see jaxgrasp/experiments/lfd_program.py).
experiment: lfd-program
targets: [cylinder, rectangle, round, square]
tests_per_object: 100
train_per_demonstrator: 24
fps: 20.0
side_px: 64
render_px: 128
window: 15
cnn: {steps: 1500, batch_size: 64, learning_rate: 0.002, checkpoint_every: 250, widths: [16, 32, 32, 32], strided: 2, hand_weight: 1.0}
tcn: {steps: 1500, batch_size: 64, learning_rate: 0.001, checkpoint_every: 250, channels: 128, dilations: [1, 2, 4], dropout: 0.3}
decode: grammar
graspnet:
  enabled: true
  view: {side_px: 128, metres_per_px: 0.002, crop_px: 64, ggcnn_px: 96, candidate_grid: 3, candidate_spacing_m: 0.008}
  demos: {per_demonstrator: 20, negatives: 2, negative_offset_m: [0.016, 0.03]}
  train: {steps: 2000, batch_size: 64, learning_rate: 0.002, angle_weight: 1.0, group: klein, checkpoint_every: 500}
# GraspNet's yaw turned square to a box's faces (its outline's yaw in the first frame)
square_grasp: true
calibration_noise_px: 0.2
approach_m: 0.1
tolerance_mm: 10.0
tolerance_deg: 10.0
gripper: {max_opening: 0.10, finger_kp: 300.0, friction: 1.0}
friction: 0.8
chunk: 20
seeds: [0]
# --quick: a real but small run for the 2-core CPU (one object, two demonstrations)
quick: ["targets=[rectangle]", "tests_per_object=2", "chunk=2", "train_per_demonstrator=2", "cnn.steps=60", "cnn.checkpoint_every=30", "tcn.steps=60", "tcn.checkpoint_every=30", "graspnet.demos.per_demonstrator=5", "graspnet.train.steps=300"]
