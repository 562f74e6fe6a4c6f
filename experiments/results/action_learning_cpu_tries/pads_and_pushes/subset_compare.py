"""Success of a subset log against the same episodes of other logs (each, where it has them).
usage (repository root): python subset_compare.py SUBSET.jsonl LOG [LOG ...]"""
import json, sys

sub = {e["episode"]: e["success"] for e in map(json.loads, open(sys.argv[1]))}
print(f"{sys.argv[1]}: {sum(sub.values())} of {len(sub)}")
for path in sys.argv[2:]:
    log = {e["episode"]: e["success"] for e in map(json.loads, open(path))}
    both = [i for i in sub if i in log]
    won = sum(sub[i] and not log[i] for i in both)
    lost = sum(log[i] and not sub[i] for i in both)
    print(f"  {path}: {sum(log[i] for i in both)} of {len(both)} there; "
          f"subset {sum(sub[i] for i in both)}; won {won} lost {lost}")
