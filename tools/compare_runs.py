#!/usr/bin/env python3
"""compare_runs.py A B [ROOT...]: every file under the output folders A and B
compared, dropping only timing fields (JSON keys seconds, timings_s,
stage_seconds, *_seconds, wall_s, the evaluation's per-stage <stage>_s, and
run.json's file sizes) and run-id / date lines; the ROOTs (the output and
source trees) are made equal where paths name them. Prints each difference
and exits 1 when any file differs or is missing on one side."""
import json, os, re, sys
A, B = sys.argv[1], sys.argv[2]
# roots whose paths appear in the files (the output and source trees), made equal
ROOTS = sys.argv[3:] + [A, B]
RUN = re.compile(rb'\d{4}-\d{2}-\d{2}T\d{6}Z-[0-9a-f]{8}')
DATE = re.compile(rb'generated: \d{4}-\d{2}-\d{2}')
TIMING_KEYS = {'seconds', 'timings_s', 'stage_seconds', 'run_id', 'wall_s', 'elapsed_s', 'timings', 'bytes'}
# the evaluation's per-method stage times
STAGE_TIMES = {s + '_s' for s in ('inputs', 'prep', 'rigid', 'segment', 'deform', 'path', 'heights', 'feed', 'export')}
def is_timing(k):
    return k in TIMING_KEYS or k in STAGE_TIMES or k.endswith('_seconds') or k.startswith('seconds')
def clean(v):
    if isinstance(v, dict):
        return {k: clean(x) for k, x in v.items() if not is_timing(k)}
    if isinstance(v, list):
        return [clean(x) for x in v]
    if isinstance(v, str):
        for r in ROOTS:
            v = v.replace(r, 'ROOT')
        return re.sub(RUN.pattern.decode(), 'RUN', v)
    return v
def lines(p):
    data = open(p, 'rb').read()
    for r in ROOTS:
        data = data.replace(r.encode(), b'ROOT')
    return [l for l in data.split(b'\n') if not RUN.search(l) and not DATE.search(l)]
def files(root):
    out = set()
    for dp, _, fs in os.walk(root):
        for f in fs:
            out.add(os.path.relpath(os.path.join(dp, f), root))
    return out
fa, fb = files(A), files(B)
bad = 0
for f in sorted(fa ^ fb):
    print('only in', A if f in fa else B, f); bad += 1
same = 0
for f in sorted(fa & fb):
    pa, pb = os.path.join(A, f), os.path.join(B, f)
    if f.endswith('.json'):
        try:
            ja, jb = (clean(json.load(open(q), parse_constant=lambda c: c)) for q in (pa, pb))
        except ValueError:
            ja, jb = lines(pa), lines(pb)
        ok = ja == jb
    elif f.endswith('.html'):
        # the report embeds eval.json: compare it without timing numbers
        ta = re.sub(rb'"(seconds|wall_s|[a-z_]*_seconds|(inputs|prep|rigid|segment|deform|path|heights|feed|export)_s)": ?[0-9.e+-]+', b'', b'\n'.join(lines(pa)))
        tb = re.sub(rb'"(seconds|wall_s|[a-z_]*_seconds|(inputs|prep|rigid|segment|deform|path|heights|feed|export)_s)": ?[0-9.e+-]+', b'', b'\n'.join(lines(pb)))
        ok = ta == tb
    else:
        ok = lines(pa) == lines(pb)
    if ok:
        same += 1
    else:
        bad += 1; print('DIFFERS', f)
print(f'{same} files identical, {bad} differ or missing')
sys.exit(1 if bad else 0)
