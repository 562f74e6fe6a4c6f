# Paper A, Table 5: target localisation with the stereo-like eye-in-hand camera (100 mm shift),
# simulated (MuJoCo renders; see jaxgrasp/experiments/eye_in_hand_localization.py for the
# setting). Targets after paper A's kinds, as primitives: a beam, a sponge, a bottle seen from
# above (upright cylinder), a ring (flat cylinder), a triangular block. Orientation is scored on
# the elongated ones (a disk or a triangle has no principal axis).
experiment: eye-in-hand-localization
robot: melfa_rv3sd
camera: {width: 640, height: 480, dfov_deg: 78.0, flange_offset_m: 0.05}
tray: {center: [0.38, 0.0], half_extents: [0.17, 0.27], wall_height: 0.04, placement_radius_m: 0.04}
hand_eye: {n_poses: 20, noise_px: 0.2}
camera_height_m: 0.3
baseline_m: 0.1
block_size: 11
max_mme: 0.15
max_target_height_m: 0.12
targets:
  - {name: beam, shape: box, size: [0.06, 0.015, 0.015], material: matte, rgba: [0.85, 0.75, 0.3, 1]}
  - {name: sponge, shape: box, size: [0.045, 0.03, 0.02], material: matte, rgba: [0.9, 0.85, 0.4, 1]}
  - {name: bottle, shape: cylinder, size: [0.03, 0.05], material: matte, rgba: [0.4, 0.7, 0.9, 1]}
  - {name: ring, shape: cylinder, size: [0.035, 0.01], material: matte, rgba: [0.9, 0.5, 0.4, 1]}
  - {name: block, shape: prism, size: [0.04, 0.02], material: matte, rgba: [0.5, 0.85, 0.5, 1]}
elongated: [beam, sponge]
n_trials: 200
seeds: [0]
quick: ["n_trials=12"]
