#!/bin/bash
# Usage: FRONT=400 OUT=/tmp/minimal tools/minimal_jobs.sh (issue 39: each part with a table at its base,
# the arm FRONT mm behind it; a refusal gets remedy 1 applied, planned again, rapidchecker run).
# Minimal jobs: the part 0.6 m in front of the arm at the origin.
D=${DEBURR:-target/release/deburr}; FRONT=${FRONT:-600}; OUT=${OUT:-/tmp/minimal}
for part in cover flange extrusion housing3 boss trilobe; do
  d=$OUT/$part; rm -rf $d; mkdir -p $d
  $D synth --part $part --seed 1 --merged --out $d > /dev/null 2>&1
  job=$d/$part.deburr.toml
  python3 - "$job" "$d/ground_truth.json" "$FRONT" <<'PY'
import json,sys,re
job,gt=sys.argv[1],sys.argv[2]
c=json.load(open(gt))["contour_robot"]
x=sum(p[0] for p in c)/len(c)-float(sys.argv[3]); y=sum(p[1] for p in c)/len(c)
s=open(job).read()
ident="T_world_from_base = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]"
assert ident in s
s=s.replace(ident,f"T_world_from_base = [[1.0, 0.0, 0.0, {x}], [0.0, 1.0, 0.0, {y}], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]")
g=json.load(open(gt))
T=g["T_robot_from_part"]
zs=[T[2][0]*p[0]+T[2][1]*p[1]+T[2][3] for p in g["contour_part"]]
s=s.replace("[cell]\n", f"[cell]\ntable_z_mm = {min(zs)-1.0}\n",1)
open(job,'w').write(s)
PY
  $D plan $job --out $d/run > $d/plan.log 2>&1; rc=$?
  fails=$(python3 -c "import json;r=json.load(open('$d/run/report.json'));print([c['id'] for c in r['gate']['checks'] if c['verdict']=='fail'], [m['kind'] for m in r.get('remedies',[])][:3], 'A5', r['robot'].get('min_wrist_deg'))")
  echo "$part: rc=$rc $fails"
  if [ $rc -eq 3 ]; then
    $D remedy $job 1 > $d/remedy.log 2>&1
    $D plan $job --out $d/run2 > $d/plan2.log 2>&1; rc2=$?
    after=$(python3 -c "import json;r=json.load(open('$d/run2/report.json'));print([c['id'] for c in r['gate']['checks'] if c['verdict']=='fail'], 'A5', round(r['robot'].get('min_wrist_deg') or 0,1), 'collision', r['robot'].get('collision') is None)")
    rck=""; [ -f $d/run2/program.mod ] && rck=$(python3 -m rapidchecker $d/run2/program.mod 2>&1 | tail -1)
    echo "   after remedy 1: rc=$rc2 $after; rapidchecker: $rck"
  fi
done
