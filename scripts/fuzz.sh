#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz/ (clang, AddressSanitizer and
# UndefinedBehaviorSanitizer) into build-fuzz/ and runs each of them for
# SECONDS (default 60) on a copy of its seed corpus fuzz/corpus/<target>.
#
#   scripts/fuzz.sh [SECONDS] [TARGET...]
#
# Prints one line per target: executions, executions/s and the result (ok,
# crash, leak, timeout, oom). Exits non-zero when any target found something;
# the input that did is kept in fuzz-artifacts/<target>/ (gitignored), the
# log in build-fuzz/runs/<target>.log. FUZZ_ARGS adds libFuzzer flags (e.g.
# FUZZ_ARGS=-runs=1000000 scripts/fuzz.sh 3600 cityjson).
set -euo pipefail
cd "$(dirname "$0")/.."

seconds="${1:-60}"
shift || true
all_targets=(seed_pairs calibrated_pairs cameras texture_coords cam_json cityjson citygml citygml3
  image checkpoint)
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=("${all_targets[@]}")

# clang with the libFuzzer and sanitizer runtimes (Debian: clang, libclang-rt-dev).
fuzzer_runtime_ok() {
  command -v clang++ >/dev/null 2>&1 &&
    echo 'extern "C" int LLVMFuzzerTestOneInput(const unsigned char*, unsigned long) { return 0; }' |
    clang++ -x c++ - -fsanitize=fuzzer,address,undefined -o /dev/null >/dev/null 2>&1
}
if ! fuzzer_runtime_ok; then
  echo "fuzz.sh: clang with libFuzzer missing; running scripts/install-deps.sh"
  scripts/install-deps.sh
fi

build_start=$(date +%s)
cmake -S fuzz -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ >/dev/null
cmake --build build-fuzz -j"$(nproc)" -- --no-print-directory >build-fuzz/build.log 2>&1 || {
  tail -50 build-fuzz/build.log
  echo "fuzz.sh: build failed (build-fuzz/build.log)" >&2
  exit 1
}
echo "fuzz.sh: built the fuzz targets in $(($(date +%s) - build_start)) s"

# Per-target input limits: line files and JSON are small, models and images
# a little larger; longer inputs only slow the search down.
max_len_of() {
  case "$1" in
    seed_pairs | calibrated_pairs | cameras | cam_json) echo 4096 ;;
    citygml | citygml3 | image) echo 16384 ;;
    *) echo 8192 ;;
  esac
}

# The quarantine is cut from 256 MB to 32 MB: it still holds everything an
# input frees (kilobytes to a few MB), and recycling hot pages doubles the
# executions per second (measured on seed_pairs). Leak checking stays on.
export ASAN_OPTIONS="${ASAN_OPTIONS:-quarantine_size_mb=32}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$PWD/fuzz/lsan.supp}"
# The targets write each input to a file (the parsers take paths): a RAM
# folder keeps that from waiting on the disk.
tmp_root=/dev/shm
[ -d "$tmp_root" ] && [ -w "$tmp_root" ] || tmp_root="$PWD/build-fuzz/tmp"
mkdir -p "$tmp_root" build-fuzz/runs
export OPENCV_LOG_LEVEL=ERROR

failed=0
results=()
for t in "${targets[@]}"; do
  bin="build-fuzz/${t}_fuzzer"
  [ -x "$bin" ] || { echo "fuzz.sh: no target $t" >&2; exit 2; }
  corpus="build-fuzz/runs/${t}_corpus"
  rm -rf "$corpus" && mkdir -p "$corpus" "fuzz-artifacts/$t"
  cp fuzz/corpus/"$t"/* "$corpus"/
  extra=()
  case "$t" in
    # libcitygml leaks its half-built model on most malformed files (see
    # fuzz/lsan.supp); checking for leaks after each such input costs a full
    # LeakSanitizer scan and cut the rate to ~10 exec/s. The check at exit
    # still covers the whole run, suppressions applied.
    # citygml3's mutations that drop the 3.0 namespace reach libcitygml too.
    citygml | citygml3) extra=(-detect_leaks=0) ;;
    # OpenCV's imread prints a line to stderr for every rejected file;
    # sanitizer and libFuzzer reports still reach the log.
    image) extra=(-close_fd_mask=2) ;;
  esac
  dict=()
  [ -f "fuzz/dict/$t.dict" ] && dict=(-dict="fuzz/dict/$t.dict")
  log="build-fuzz/runs/$t.log"
  # citygml runs in processes of at most 15 s on the same corpus: the
  # suppressed libcitygml leak (~80 kB per malformed file) would otherwise
  # pile up past the RSS limit (2.5 GB after ~30k inputs, 40 s at 800/s).
  chunk="$seconds"
  case "$t" in citygml | citygml3) [ "$chunk" -gt 15 ] && chunk=15 ;; esac
  rc=0 execs=0 elapsed=0 procs=0
  : >"$log"
  while [ "$rc" -eq 0 ] && [ "$elapsed" -lt "$seconds" ]; do
    part=$((seconds - elapsed < chunk ? seconds - elapsed : chunk))
    start=$(date +%s)
    before=$(grep -c '^stat::number_of_executed_units' "$log" || true)
    # shellcheck disable=SC2086
    TMPDIR="$tmp_root" "$bin" "$corpus" -max_total_time="$part" -timeout=25 -rss_limit_mb=2560 \
      -max_len="$(max_len_of "$t")" "${dict[@]}" -artifact_prefix="fuzz-artifacts/$t/" \
      -keep_seed=1 -print_final_stats=1 "${extra[@]}" ${FUZZ_ARGS:-} >>"$log" 2>&1 || rc=$?
    elapsed=$((elapsed + $(date +%s) - start)) procs=$((procs + 1))
    n=0
    if [ "$(grep -c '^stat::number_of_executed_units' "$log" || true)" -gt "$before" ]; then
      n=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
    fi
    execs=$((execs + ${n:-0}))
    # -runs=N ends a process early: the target has had its executions.
    [ "$(date +%s)" -lt $((start + part)) ] && break
  done
  # libFuzzer's own average for one process; over several, per wall second.
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  [ "$procs" -gt 1 ] && rate=$((execs / (elapsed > 0 ? elapsed : 1)))
  if [ "$rc" -eq 0 ]; then
    result=ok
  else
    failed=1
    if grep -q "ERROR: libFuzzer: timeout" "$log"; then
      result=timeout
    elif grep -q "out-of-memory" "$log"; then
      result=oom
    elif grep -q "LeakSanitizer" "$log"; then
      result=leak
    else
      result=crash
    fi
    result="$result (rc $rc, see $log and fuzz-artifacts/$t/)"
  fi
  results+=("$(printf '%-18s %12s %10s  %s' "$t" "${execs:-?}" "${rate:-?}" "$result")")
  echo "${results[-1]}"
done

echo
printf '%-18s %12s %10s  %s\n' target executions exec/s result
printf '%s\n' "${results[@]}"
exit "$failed"
