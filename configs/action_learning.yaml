# Paper A, Tables 6-7 and Fig. 17: grasp success without / with action learning at cycle limits
# 2 and 3, simulated (MuJoCo renders and physics; see jaxgrasp/experiments/action_learning.py).
# Every condition runs the same scenes: episode i drops 4-8 of paper A's ten classes into the
# tray from seed i. Weights: the eight indicators of jaxgrasp.learning.action_learning (empty =
# its defaults, which sum to 100); beta_p between paper A's 60 and 70.
experiment: action-learning
robot: melfa_rv3sd
n_episodes: 500
n_objects: [4, 8]
cycle_limits: [2, 3]
beta_p: 65.0
weights: {}
workers: 2
ablation: true
seeds: [0]
quick: ["n_episodes=4"]
