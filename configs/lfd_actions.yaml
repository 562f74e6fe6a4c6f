# Paper B, Sec. 5.5, Table 5.5: action-primitive recognition from rendered human demonstrations
# (five demonstrators, leave one out), a frame CNN trained from scratch here feeding an LSTM and a
# temporal-convolution model, 15-frame sliding-window vote; beyond the paper, a whole-video
# bidirectional GRU with grammar decoding and move kinds from the tracked path's bend; simulated (see
# jaxgrasp/experiments/lfd_actions.py).
experiment: lfd-actions
demos_per_demonstrator: 24
fps: 20.0
side_px: 64
render_px: 128
window: 15
folds: [0, 1, 2, 3, 4]
cnn: {steps: 1000, batch_size: 64, learning_rate: 0.002, checkpoint_every: 250, widths: [16, 32, 32, 32], strided: 2, hand_weight: 1.0}
# paper B's LSTM has 2,000 hidden units on GoogLeNet's 1,024 features; ours reads 128 features
lstm: {steps: 1500, batch_size: 64, learning_rate: 0.001, checkpoint_every: 250, hidden: 256, projection: 128, dropout: 0.3}
tcn: {steps: 1500, batch_size: 64, learning_rate: 0.001, checkpoint_every: 250, channels: 128, dilations: [1, 2, 4], dropout: 0.3}
# beyond paper B: a whole-video bidirectional GRU on the stickers' tracks (batch_size: videos;
# warp: training videos replayed up to 1.2 x faster or slower)
video: {steps: 1200, batch_size: 16, learning_rate: 0.003, checkpoint_every: 250, hidden: 64, layers: 2, dropout: 0.2, cell: gru, warp: 0.2}
seeds: [0]
# --quick: a real but small run for the 2-core CPU (one fold)
quick: ["demos_per_demonstrator=2", "folds=[4]", "cnn.steps=60", "cnn.checkpoint_every=30", "lstm.steps=60", "lstm.checkpoint_every=30", "tcn.steps=60", "tcn.checkpoint_every=30", "video.steps=60", "video.checkpoint_every=30"]
