import json,sys,collections
new=[json.loads(l) for l in open(sys.argv[1])]
base={e['episode']:e for e in map(json.loads,open(sys.argv[2]))}
by=collections.defaultdict(lambda:[0,0,0]); w=l=0
for e in new:
    b=base[e['episode']]; s=by[e['label']]; s[0]+=e['success']; s[1]+=b['success']; s[2]+=1
    w+= e['success'] and not b['success']; l+= b['success'] and not e['success']
print({k:f"{v[0]}/{v[2]} (base {v[1]})" for k,v in by.items()}, 'won',w,'lost',l, 'n',len(new))
ng=sum('grasp' not in a['action'] for e in new for a in e['attempts']); ngb=sum('grasp' not in a['action'] for e in new for a in base[e['episode']]['attempts'])
print('no-grasp cycles', ng, 'base', ngb)
