#!/usr/bin/env bash
# Benches every network at the reference sizes in one run and writes one
# JSON per measurement plus OUT/bench.json (all of them, with the sgemm
# baseline each process measured) and a table on stdout.
#
#   scripts/bench/all.sh [OUT]            (default OUT: results/bench)
#   REPEAT=3 SYNTHETIC=1 scripts/bench/all.sh results/bench
#
# SYNTHETIC=1 passes --synthetic-weights (weight files that are missing are
# replaced by ones with the official shapes: the times hold, the matches
# mean nothing). Needs a built ./build/citymatch.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-results/bench}
repeat=${REPEAT:-3}
bin=${CITYMATCH:-build/citymatch}
extra=()
if [ "${SYNTHETIC:-0}" = 1 ]; then extra+=(--synthetic-weights); fi
mkdir -p "$out"

# name | bench | method | flags (reference sizes of the speed issue's table)
runs=(
  "superpoint@1600|extract|superpoint+nn|--size 1600"
  "disk@1600|extract|disk+nn|--size 1600"
  "aliked-n16@1600|extract|aliked+nn|--size 1600"
  "xfeat@1600|extract|xfeat+nn|--size 1600"
  "lightglue_2048|match|superpoint+lightglue|--size 1600 --keypoints 2048"
  "superglue_2048|match|superpoint+superglue|--size 1600 --keypoints 2048"
  "lighterglue|match|xfeat+lighterglue|--size 1600 --keypoints 2048"
  "loftr_1024|match|loftr|--size 1024"
  "sift@1600|extract|sift+flann|--size 1600"
)
failed=0
for r in "${runs[@]}"; do
  IFS='|' read -r name bench method flags <<<"$r"
  echo "== $name: citymatch bench $bench --method $method $flags" >&2
  # shellcheck disable=SC2086
  if ! "$bin" bench "$bench" --method "$method" $flags --repeat "$repeat" "${extra[@]}" \
      --json "$out/$name.json" >"$out/$name.txt" 2>&1; then
    echo "   failed (see $out/$name.txt)" >&2
    failed=$((failed + 1))
  fi
done

/usr/bin/python3 - "$out" "${runs[@]}" <<'PY'
import json, os, sys
out, runs = sys.argv[1], sys.argv[2:]
results = {}
for r in runs:
    name = r.split("|")[0]
    path = os.path.join(out, name + ".json")
    if os.path.exists(path):
        with open(path) as f:
            results[name] = json.load(f)
tmp = os.path.join(out, "bench.json.tmp")
with open(tmp, "w") as f:
    json.dump(results, f, indent=2)
os.replace(tmp, os.path.join(out, "bench.json"))
print("| part | median s | GFLOP | GFLOP/s | sgemm GFLOP/s | share of sgemm | peak MiB |")
print("|---|---:|---:|---:|---:|---:|---:|")
for name, j in results.items():
    t = j["extract"] if j["bench"] == "extract" else j["match"]
    n = j["network"]
    share = n.get("share_of_sgemm")
    print("| %s | %.3f | %.1f | %.1f | %.1f | %s | %.0f |" % (
        name, t["median_s"], n["flops"] / 1e9, n["gflops_per_s"], n["sgemm_gflops_per_s"],
        "-" if share is None else "%.0f %%" % (100 * share), j["peak_rss_mib"]))
PY
echo "wrote $out/bench.json" >&2
exit $((failed > 0))
