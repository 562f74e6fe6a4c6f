"""Precision and recall of the pin test on the scissors' first views (pin_features_scissors.json:
ground truth against the neighbour's top above its class height, excess_mm): the open bound
(excess >= 4 mm) and the bounded one (4 <= excess <= 16 mm, twice the scissors' 8 mm), both with
10 or more border pixels. usage: pin_thresholds.py (from this folder)"""
import json

import numpy as np

r = json.load(open("pin_features_scissors.json"))
pins = sum(x["gt"] for x in r)
for lo, hi in ((4, np.inf), (4, 16)):
    sel = [x for x in r if np.isfinite(x["excess_mm"]) and lo <= x["excess_mm"] <= hi and x["n_shared"] >= 10]
    tp = sum(x["gt"] for x in sel)
    print(f"{lo} <= excess <= {hi} mm: fires {len(sel)}, precision {tp / len(sel):.2f}, recall {tp / pins:.2f}")
