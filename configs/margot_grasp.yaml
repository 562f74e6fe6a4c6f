# Paper C (MARGOT), Secs. 3.1-3.4, Table 6: the whole pipeline (capture, tracking, CLAHE,
# segmentation, post-processing, contour, grasp points, monocular depth) and the grasp in MuJoCo,
# on metallic parts; simulated (see jaxgrasp/experiments/margot_grasp.py for the setting).
# The segmenter is the committed margot-segmentation run's fine-tuned network.
experiment: margot-grasp
robot: prbt6
camera: {width: 640, height: 480, dfov_deg: 55.0, flange_offset_m: 0.05}
parts:
  - {name: block, shape: box, size: [0.03, 0.018, 0.015], material: brushed, mass: 0.15}
  - {name: cylinder, shape: cylinder, size: [0.02, 0.02], material: metallic, mass: 0.15}
  - {name: nut, shape: prism, size: [0.024, 0.012], material: brushed, mass: 0.1}
trials: 201
segmenter: experiments/results/margot_segmentation_cpu/segmenters/finetuned
tracker: medianflow  # the best box of docs/perception.md's Table 4 with SIFT (it scales with the descent)
heights_m: [0.45, 0.35]
n_frames: 5
baseline_m: 0.03
placement_m: 0.03
mu: 0.5
pad_length_m: 0.02
tcp_offset_m: 0.15
gripper: {max_opening: 0.09, finger_kp: 300.0, friction: 1.0}
friction: 0.5
chunk: 67
seeds: [0]
# --quick: a real but small run for the 2-core CPU
quick: ["trials=3", "chunk=1"]
