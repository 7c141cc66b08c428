#!/usr/bin/env bash
# Coverage-guided fuzzing by hand (not CI: CI runs the seeded mutation
# loop in tests/io_broken.rs for 20 s). Needs the nightly toolchain and
# cargo-fuzz (`cargo +nightly install cargo-fuzz --locked`).
#
#   fuzz/run.sh TARGET [SECONDS] [extra libFuzzer flags]
#   fuzz/run.sh seeds            # only (re)write the seed corpora
#
# TARGET: ply stl obj pcd xyz e57 load stream job. Seeds come from the
# test suite's generated files and the real files in ../shared/data
# (written to target/fuzz-seeds, never into the repository); the growing
# corpus lives in target/fuzz-corpus/TARGET, crashes in
# fuzz/artifacts/TARGET. A crash, once fixed, is copied to
# tests/fuzz_regressions/ as FORMAT-name (see the README there), where
# every `cargo test` replays it.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
seeds="$root/target/fuzz-seeds"
if [ ! -d "$seeds" ] || [ "${1:-}" = seeds ]; then
    rm -rf "$seeds"
    DEBURR_FUZZ_SEED_DIR="$seeds" cargo test --no-default-features --test io_broken write_fuzz_seeds -- --ignored --quiet
fi
[ "${1:-}" = seeds ] && exit 0
target=${1:?usage: fuzz/run.sh TARGET [SECONDS]}
secs=${2:-3600}
shift $(( $# >= 2 ? 2 : 1 ))
dict=()
case $target in
    load|stream) dict=(-dict="$root/fuzz/dict/ply.dict") ;;
    *) [ -f "$root/fuzz/dict/$target.dict" ] && dict=(-dict="$root/fuzz/dict/$target.dict") ;;
esac
corpus="$root/target/fuzz-corpus/$target"
mkdir -p "$corpus"
cd fuzz
# -s none: no sanitizer (safe Rust; the panics and aborts are what is
# looked for), debug assertions on (overflow panics), release speed.
exec cargo +nightly fuzz run -s none --debug-assertions "$target" "$corpus" "$seeds/$target" -- \
    -max_total_time="$secs" -max_len=262144 -rss_limit_mb=4096 -timeout=20 -print_final_stats=1 "${dict[@]}" "$@"
