#!/usr/bin/env bash
# The output sets a restructuring must leave byte-identical (issue 35), made
# by one deburr binary from one source tree:
#
#   tools/run_outputs.sh BIN TREE OUT [eval|corpus]
#
# writes OUT/demo (the demo's plan), OUT/flange_synth and OUT/flange_plan
# (synth --part flange --seed 3, planned), and with `eval` OUT/eval
# (eval --part all --seeds 3) or with `corpus` OUT/corpus (eval --corpus
# corpus/corpus.toml --seeds 1 --merged; corpus.toml's paths are relative to
# it, so TREE must have ../shared beside it). Compare two such folders with
#
#   tools/compare_runs.py OUT_A/demo OUT_B/demo OUT_A OUT_B TREE_A TREE_B
#
# which drops only the timing fields and run-id / date lines.
set -euo pipefail
BIN=$1; TREE=$2; OUT=$3
mkdir -p "$OUT"
cd "$TREE"
"$BIN" plan assets/demo/demo.deburr.toml --out "$OUT/demo" > "$OUT/demo.log" 2>&1 || true
"$BIN" synth --part flange --seed 3 --out "$OUT/flange_synth" > "$OUT/flange_synth.log" 2>&1
"$BIN" plan "$OUT"/flange_synth/*.deburr.toml --out "$OUT/flange_plan" > "$OUT/flange_plan.log" 2>&1 || true
case "${4:-}" in
    eval) "$BIN" eval --part all --seeds 3 --out "$OUT/eval" > "$OUT/eval.log" 2>&1 ;;
    corpus) "$BIN" eval --corpus corpus/corpus.toml --seeds 1 --merged --out "$OUT/corpus" > "$OUT/corpus.log" 2>&1 ;;
esac
