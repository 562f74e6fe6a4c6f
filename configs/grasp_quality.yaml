# Beyond papers B and C: does the antipodal score predict physical success? Simulated (MJX; see
# jaxgrasp/experiments/grasp_quality.py). Perception noise and a lower friction than lfd-grasp
# make failures possible. The irregular prism is a convex pentagon given by its vertices.
experiment: grasp-quality
objects:
  - {name: cylinder, shape: cylinder, size: [0.025, 0.04]}
  - {name: rectangle, shape: box, size: [0.05, 0.02, 0.015]}
  - {name: round, shape: cylinder, size: [0.035, 0.012]}
  - {name: square, shape: box, size: [0.03, 0.03, 0.015]}
  - {name: triangle, shape: prism, size: [0.035, 0.015], sides: 3}
  - {name: pentagon, shape: prism, size: [0.035, 0.015], sides: 5}
  - {name: irregular, shape: prism, size: [0.04, 0.015], vertices: [[-0.03, -0.02], [0.025, -0.025], [0.035, 0.015], [-0.005, 0.03], [-0.035, 0.005]]}
attempts: 20
top_k: 32
n_random: 8
workspace_half_extent_m: 0.1
noise: {position_m: 0.003, yaw_deg: 3.0}
scorer: {mu: 0.5, pad_length: 0.024, n_samples: 96}
gripper: {max_opening: 0.10, finger_kp: 300.0, friction: 0.6}
friction: 0.5
chunk: 49
seeds: [0]
quick: ["attempts=2", "objects=[{name: rectangle, shape: box, size: [0.05, 0.02, 0.015]}, {name: triangle, shape: prism, size: [0.035, 0.015], sides: 3}]"]
