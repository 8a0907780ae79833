#!/usr/bin/env bash
# City-scale figures: generates procedural cities of 10^3, 10^4 and 10^5
# textured walls (`synth --procedural --city`), then measures loading the
# facades folder, localize's candidate selection at priors (`bench facades`)
# and `pairs` for the city's camera list with and without occlusion, each
# under /usr/bin/time -v (wall time, peak RSS).
#
#   scripts/bench/city_scale.sh [BUILD_DIR] [WORK_DIR] [SIZES...]
#
# SIZES are building counts (4 walls each; default 250 2500 25000). Cameras:
# buildings / 2.5 (10^4 for 10^5 walls). Prints one table at the end.
set -euo pipefail

build=${1:-build}
work=${2:-$(mktemp -d)}
shift $(( $# > 2 ? 2 : $# )) || true
sizes=("$@")
[ ${#sizes[@]} -eq 0 ] && sizes=(250 2500 25000)
bin="$build/citymatch"
max_distance=${MAX_DISTANCE:-50}
raster=${RASTER:-2048}
mkdir -p "$work"

# Runs a command under /usr/bin/time -v; prints "seconds rss_mib".
timed() {
  local log="$work/time.log"
  /usr/bin/time -v "$@" > "$work/out.log" 2> "$log" || { cat "$work/out.log" "$log" >&2; exit 1; }
  local wall rss
  wall=$(sed -n 's/.*Elapsed (wall clock) time (h:mm:ss or m:ss): //p' "$log" |
    awk -F: '{ s = 0; for (i = 1; i <= NF; ++i) s = s * 60 + $i; print s }')
  rss=$(sed -n 's/.*Maximum resident set size (kbytes): //p' "$log")
  echo "$wall $(awk -v k="$rss" 'BEGIN { printf "%.1f", k / 1024 }')"
}

echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) cores"
rows=()
for n in "${sizes[@]}"; do
  dir="$work/city_$n"
  if [ ! -f "$dir/texture_coords.json" ]; then
    echo "== synth --procedural --city $n"
    read -r t m < <(timed "$bin" synth --procedural --city "$n" --out "$dir")
    echo "   $t s, $m MiB"
  fi
  walls=$(( n * 4 ))
  cams=$(grep -c . "$dir/cameras.txt")
  echo "== bench facades ($walls walls)"
  read -r t_bench m_load < <(timed "$bin" bench facades --facades "$dir" --repeat 3)
  cat "$work/out.log"
  load=$(sed -n 's/^load (.*): median \([0-9.]*\) \([a-z]*\).*/\1 \2/p' "$work/out.log")
  echo "== pairs ($walls walls x $cams cameras, --max-distance $max_distance)"
  read -r t_pairs m_pairs < <(timed "$bin" pairs --facades "$dir" --cameras "$dir/cameras.txt" \
    --out "$dir/pairs.txt" --max-distance "$max_distance")
  cat "$work/out.log"
  echo "== pairs --occlusion"
  read -r t_occ m_occ < <(timed "$bin" pairs --facades "$dir" --cameras "$dir/cameras.txt" \
    --out "$dir/pairs_occlusion.txt" --max-distance "$max_distance" --occlusion)
  cat "$work/out.log"
  rows+=("$walls $cams | load $load (RSS $m_load MiB) | pairs $t_pairs s ($m_pairs MiB) | with occlusion $t_occ s ($m_occ MiB)")
done
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "walls cameras | load | pairs | pairs --occlusion"
printf '%s\n' "${rows[@]}"
