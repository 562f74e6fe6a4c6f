# A sweep of paper D's residual + sine IK MLP (one model, one seed, from the quick setting):
# learning rate x minibatch size, ranked by the mean test position error.
#   jaxgrasp sweep configs/sweep_ik_mlp.yaml                  # here, trial after trial
#   jaxgrasp sweep configs/sweep_ik_mlp.yaml --backend ray    # Ray Tune, one GPU per trial
#   jaxgrasp sweep configs/sweep_ik_mlp.yaml --search optuna --trials 12 \
#       --grid train.learning_rate=log:1e-4:3e-2              # optuna over a range instead
reproduction: ik-mlp
quick: true
set:
  - "models=[{name: residual_sine, depth: 5, width: 81, residual: true, activation: sine}]"
  - "seeds=[0]"
  - "refine_steps=[]"
grid:
  train.learning_rate: [0.001, 0.003, 0.01]
  train.batch_size: [128, 256]
metric: "residual_sine: test position error, mean ("
mode: min
