#!/usr/bin/env bash
# The fault run of issue 36: plans of the bundled demo into one output folder
# (holding files of the user's) killed with SIGKILL and SIGINT at N moments
# each, a disk filling during the write (a small tmpfs, in a private mount
# namespace), and R plans raced into one folder. After each, the folder must
# hold exactly one run (tools/check_run_folder.py) and the user's files byte
# for byte. Usage: tools/fault_run.sh BIN [N] [R]   (prints one line a case
# and a summary; exit 1 if any case lost something).
set -u
BIN=$(realpath "$1"); N=${2:-10}; R=${3:-20}
HERE=$(dirname "$(realpath "$0")")
CHECK="$HERE/check_run_folder.py"
W=$(mktemp -d); trap 'rm -rf "$W"' EXIT
OUT="$W/out"
bad=0
"$BIN" plan --out "$OUT" > /dev/null 2>&1 || { echo "the first plan failed"; exit 1; }
echo mine > "$OUT/notes.txt"; mkdir "$OUT/.git"; echo ref > "$OUT/.git/HEAD"
cp "$OUT/program.mod" "$OUT/program_hand_edited.mod"
USERS="notes.txt=$(sha256sum < "$OUT/notes.txt" | cut -d' ' -f1) .git/HEAD=$(sha256sum < "$OUT/.git/HEAD" | cut -d' ' -f1) program_hand_edited.mod=$(sha256sum < "$OUT/program_hand_edited.mod" | cut -d' ' -f1)"
t0=$(date +%s.%N); "$BIN" plan --out "$OUT" > /dev/null 2>&1; t1=$(date +%s.%N)
T=$(python3 -c "print($t1-$t0)")
echo "one plan: $T s"
verdict() { # case label
    local r; r=$(python3 "$CHECK" "$OUT" $USERS) || bad=$((bad+1))
    echo "$1: $r"
}
for sig in KILL INT; do
    for k in $(seq 1 "$N"); do
        at=$(python3 -c "print(round($T*($k-0.5)/$N, 2))")
        "$BIN" plan --out "$OUT" > /dev/null 2>&1 & pid=$!
        sleep "$at"; kill -"$sig" "$pid" 2>/dev/null; wait "$pid"; rc=$?
        verdict "SIG$sig at ${at} s (exit $rc)"
    done
done
# The next run cleans what the kills left beside the folder.
"$BIN" plan --out "$OUT" > /dev/null 2>&1; verdict "after the kills"
left=$(ls -A "$W" | grep -v '^out$' | tr '\n' ' ')
echo "left beside the folder after the next run: [${left}]"; [ -z "$left" ] || bad=$((bad+1))
# Raced runs.
pids=""; for k in $(seq 1 "$R"); do "$BIN" plan --out "$OUT" > "$W/race$k.log" 2>&1 & pids="$pids $!"; done
ok=0; refused=0; for p in $pids; do if wait "$p"; then ok=$((ok+1)); else refused=$((refused+1)); fi; done
inuse=$(cat "$W"/race*.log | grep -c "is in use")
rm -f "$W"/race*.log
verdict "$R raced runs ($ok wrote, $refused refused, $inuse of them 'in use')"
# A disk filling during the write: the folder on a small tmpfs, the free
# space ending at different files (a filler of growing size), as a folder
# inside the file system and as the mount point itself (written in place).
if unshare -rm true 2>/dev/null; then
    unshare -rm bash -c '
    BIN=$1; CHECK=$2; W=$3; cd "$W"
    mkdir -p fs; mount -t tmpfs -o size=64m tmpfs fs
    "$BIN" plan --out fs/out > /dev/null 2>&1 || { echo "plan on tmpfs failed"; exit 1; }
    set_bytes=$(du -sb fs/out | cut -f1)
    echo mine > fs/out/notes.txt; u="notes.txt=$(sha256sum < fs/out/notes.txt | cut -d" " -f1)"
    for where in inside mount; do
      for frac in 0.1 0.3 0.5 0.7 0.9; do
        if [ $where = mount ]; then umount fs; mount -t tmpfs -o size=64m tmpfs fs; mkdir fs/out; mount -t tmpfs -o size=$((set_bytes*2+65536)) tmpfs fs/out; "$BIN" plan --out fs/out > /dev/null 2>&1; echo mine > fs/out/notes.txt; target=fs/out; else target=fs/out; fi
        free=$(df -B1 --output=avail "$target" | tail -1)
        fill=$(python3 -c "print(max(0, int($free - $set_bytes*$frac)))")
        [ $where = mount ] && filler=fs/out/.filler || filler=fs/filler
        head -c "$fill" /dev/zero > "$filler" 2>/dev/null
        "$BIN" plan --out "$target" > log 2>&1; rc=$?
        rm -f "$filler"
        r=$(python3 "$CHECK" "$target" $u | sed "s/^/ /")
        echo "disk full ($where, free space ${frac} of the set) exit $rc:$r | $(grep -o "error: [^:]*: [^(]*" log | head -1)"
        [ $where = mount ] && umount fs/out
      done
    done' _ "$BIN" "$CHECK" "$W" | while read -r l; do echo "$l"; case "$l" in *WRONG*) echo "^ lost";; esac; done | tee "$W/disk.log"
    grep -q WRONG "$W/disk.log" && bad=$((bad+1))
else
    echo "disk filling: skipped (no private mount namespace)"
fi
echo "cases that lost something: $bad"
[ "$bad" -eq 0 ]
