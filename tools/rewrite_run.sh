#!/usr/bin/env bash
# Issue 36's in-place rewrite: the bundled demo planned N times while a
# script rewrites its scan in place in 16 KB blocks (the same scan 0.8 mm
# higher) starting at a random moment in the first 2 s. Every try must be
# refused ("changed while it was being planned") with nothing written.
# Usage: tools/rewrite_run.sh BIN [N]
set -u
BIN=$(realpath "$1"); N=${2:-20}
HERE=$(cd "$(dirname "$0")/.." && pwd)
W=$(mktemp -d); trap 'rm -rf "$W"' EXIT
cp "$HERE"/assets/demo/* "$W"/; cd "$W"
python3 - <<'PY'
import numpy as np
b = open('scan.ply', 'rb').read(); i = b.index(b'end_header\n') + 11
dt = np.dtype([('x', '<f4'), ('y', '<f4'), ('z', '<f4'), ('v', '<i4')])
a = np.frombuffer(b[i:], dtype=dt).copy(); a['z'] += 0.8
open('other.ply', 'wb').write(b[:i] + a.tobytes())
PY
cp scan.ply scan.orig.ply
cat > rewrite.py <<'PY'
import sys, time
path, other, delay = sys.argv[1], sys.argv[2], float(sys.argv[3])
time.sleep(delay)
src = open(other, 'rb').read()
with open(path, 'r+b') as f:
    for i in range(0, len(src), 16384):
        f.seek(i); f.write(src[i:i + 16384]); f.flush()
PY
ok=0
for k in $(seq 1 "$N"); do
    cp scan.orig.ply scan.ply; rm -rf out
    d=$(python3 -c "import random; random.seed($k); print(round(random.uniform(0.05, 2.0), 2))")
    python3 rewrite.py scan.ply other.ply "$d" & "$BIN" plan demo.deburr.toml --out out > log 2>&1; rc=$?; wait
    if [ $rc -ne 0 ] && grep -q "changed while it was being planned" log && [ ! -e out ]; then ok=$((ok+1)); r=refused; else r="NOT refused (exit $rc)"; fi
    echo "try $k: rewrite from $d s: $r"
done
echo "refused $ok of $N"
[ "$ok" -eq "$N" ]
