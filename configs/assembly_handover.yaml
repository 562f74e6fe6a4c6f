# Paper D end to end (Secs. 3-4, Figs. 11-12) on the simulated assembly cell
# (jaxgrasp/sim/assembly_cell.py): the SSD of configs/detection_assembly.yaml and the residual sine
# IK MLP of configs/ik_mlp_paper.yaml, both trained from scratch in the run, then requests for a
# random part among 3-5 of the five parts and tools and 1-3 distractors the SSD never saw, each
# served with the MLP alone (paper D) and refined by 5 Levenberg-Marquardt steps.
experiment: assembly-handover
# paper D's dataset variant with the distractors in the training renders (unlabelled: the SSD
# learns them as background), at 384 px: the long tools' thin shanks are 2-3 px wide at 320
detector:
  kind: ssd
  config: detection_assembly.yaml
  overrides: ["data.scene=assembly-d-distractors", "model.image_side=384"]
  score_threshold: 0.1
# a round part's box at >= 0.5; a tool's handle and shank boxes at a geometric mean >= 0.15 whose
# centres lie on the table the tool's handle-to-shank distance apart (+-30%); chosen on 100
# validation layouts of seed 1 (the requests' layouts are seed 0's) as the most found with no
# distractor taken
choice: {min_confidence: 0.5, min_pair_confidence: 0.15, separation_tolerance: 0.3}
ik:
  config: ik_mlp_paper.yaml
  model: residual_sine
  # the cell's side of paper D's 1 m cube: on the full cube the network's IK-branch switch fell
  # on the table (docs/assembly.md)
  overrides: ["task.cube_lo=[-0.1,-0.55,0.0]", "task.cube_hi=[0.6,0.55,0.5]"]
  seed: 0
requests: 300
parts: [3, 5]
distractors: [1, 3]
refine_steps: 5
descent_frames: 8
height_bins_m: [0.02, 0.05, 0.08, 0.11, 0.14]
video_fps: 10.0
seeds: [0]
# --quick: a real but small run for the 2-core CPU (about 3 minutes)
quick: ["requests=6", "descent_frames=4", "detector.overrides=[data.scene=assembly-d-distractors, model.image_side=384, data.train_images=96, data.test_images=16, data.shifted_images=16, train.epochs=8, timing_images=5]", "ik.overrides=['task.cube_lo=[-0.1,-0.55,0.0]', 'task.cube_hi=[0.6,0.55,0.5]', train.epochs=100, train.checkpoint_every=50]"]
