import json,sys
def load(f): return {e['episode']:e for e in map(json.loads,open(f))}
a,b=load(sys.argv[1]),load(sys.argv[2])
base=load('experiments/results/action_learning_cpu/episodes_al_limit%s.jsonl'%sys.argv[3]) if len(sys.argv)>3 else {}
common=sorted(set(a)&set(b))
sa=sum(a[i]['success'] for i in common); sb=sum(b[i]['success'] for i in common)
won=[i for i in common if b[i]['success'] and not a[i]['success']]; lost=[i for i in common if a[i]['success'] and not b[i]['success']]
print(f"n={len(common)} A={sa} B={sb} B-only={won} A-only={lost}")
if base:
    sc=sum(base[i]['success'] for i in common); print('committed', sc)
