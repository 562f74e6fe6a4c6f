# Paper C (MARGOT), Sec. 3.1.4, Table 4: the OpenCV trackers it compares, measured on rendered
# eye-in-hand videos (the PRBT descending on a sliding metallic block while a plate passes
# between them), without and with SIFT re-acquisition; simulated (see
# jaxgrasp/experiments/margot_tracking.py for the setting).
experiment: margot-tracking
robot: prbt6
camera: {width: 640, height: 480, dfov_deg: 55.0, flange_offset_m: 0.05}
n_videos: 40
n_frames: 60
trackers: [boosting, mil, kcf, tld, medianflow, mosse, csrt]
min_similarity: 0.4
reacquire_frames: 5
seeds: [0]
# --quick: a real but small run for the 2-core CPU
quick: ["n_videos=2", "n_frames=24", "trackers=[kcf, csrt]"]
