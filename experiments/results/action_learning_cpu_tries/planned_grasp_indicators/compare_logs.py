"""Pair two episode logs of the same scenes: successes per class on the episodes both have, and
the episodes won / lost by the first.  python compare_logs.py LOG_A LOG_B"""
import json,sys,collections
a={e['episode']:e for e in map(json.loads,open(sys.argv[1]))}
b={e['episode']:e for e in map(json.loads,open(sys.argv[2]))}
common=sorted(set(a)&set(b)); by=collections.defaultdict(lambda:[0,0,0])
for i in common:
    s=by[a[i]['label']]; s[0]+=a[i]['success']; s[1]+=b[i]['success']; s[2]+=1
print({k:f"{v[0]} vs {v[1]} of {v[2]}" for k,v in by.items()}, 'won',sum(a[i]['success']>b[i]['success'] for i in common),'lost',sum(a[i]['success']<b[i]['success'] for i in common))
