#!/usr/bin/python3
"""Per-pair parity of the classical methods with the seed pipeline.

Compares `citymatch eval` results with the seed Python pipeline's own
numbers (shared/reference/seed_pipeline_results.json: simBauer/To_Glue_or_not_to_Glue
at b0c34fb, torch 1.13.1, OpenCV 4.6.0, kornia v0.7.4) pair by pair:
keypoint and match counts, then every per-pair value both sides have
(precisions, errors, inliers; robust estimates at the reported threshold),
then the summaries.

  /usr/bin/python3 scripts/seed_parity.py --citymatch build/citymatch \\
      --shared ../shared --work parity_runs [--jobs 2] [--check]

runs the nine evals (v_graffiti, temple_md1500, tum_facade pairs_offline.txt;
sift+flann, orb+nn, akaze+nn) into --work (reusing results already there
unless --rerun), prints the tables, and with --check exits 1 when any pair's
keypoint or match count differs or a summary value differs by more than
1e-3. Extra arguments after `--` go to every eval (e.g. -- --fast-resize).
Standard library only.
"""

import argparse
import json
import math
import os
import subprocess
import sys

DATASETS = [
    # (reference key, eval subcommand, data folder under shared/data, extra args)
    ("hpatches_v_graffiti", "hpatches", "hpatches", []),
    ("temple_md1500", "megadepth1500", "temple_md1500", []),
    ("tum_facade_offline", "tum", "tum_facade", ["--pairs", "pairs_offline.txt"]),
]
METHODS = [("sift+flann", "sift+FLANN"), ("orb+nn", "orb+NN-opencv"), ("akaze+nn", "akaze+NN-opencv")]
SUMMARY_TOL = 1e-3
# The reference's TUM keys name the pixel threshold without its unit.
ALIASES = {"prec@5": "prec@5px", "prec@10": "prec@10px", "prec@30": "prec@30px",
           "mprec@5": "mprec@5px", "mprec@10": "mprec@10px", "mprec@30": "mprec@30px"}


def num(v):
    if v is None or v == "nan":
        return float("nan")
    if v == "inf":
        return float("inf")
    if isinstance(v, bool):
        return float(v)
    return float(v)


def same(a, b, tol):
    # Our records write a non-finite value as null (read as nan here); the
    # reference writes 'inf' or 'nan'.
    if math.isnan(a) and not math.isfinite(b):
        return True
    if math.isnan(a) and math.isnan(b):
        return True
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= tol


def threshold_keys(th):
    out = set()
    try:
        x = float(th)
    except (TypeError, ValueError):
        return out
    for s in (str(th), "%g" % x, repr(x), "%.1f" % x):
        out.add(s)
    return out


def flatten(record, best):
    """Numeric fields of a record; nested dicts keyed by threshold give the
    values at the reported threshold `best`, other nested dicts are merged."""
    flat = {}
    keys = threshold_keys(best)

    def walk(d):
        for k, v in d.items():
            if isinstance(v, dict):
                hit = [kk for kk in v if kk in keys]
                if hit:
                    sub = v[hit[0]]
                    if isinstance(sub, dict):
                        walk(sub)
                elif all(not isinstance(x, dict) for x in v.values()):
                    walk(v)
            elif isinstance(v, (int, float)) or v is None:
                flat.setdefault(k, v)

    walk(record)
    return flat


def run_eval(args, ref_key, sub, data, extra, method, out):
    if os.path.exists(os.path.join(out, "summary.json")) and not args.rerun:
        return
    cmd = [args.citymatch, "eval", sub, "--data", os.path.join(args.shared, "data", data),
           "--method", method, "--out", out, "--cache-dir", "", "--overwrite",
           "--jobs", str(args.jobs)] + extra + args.extra
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


def compare(ref, out):
    with open(os.path.join(out, "summary.json")) as f:
        summary = json.load(f)
    with open(os.path.join(out, "pairs.jsonl")) as f:
        pairs = [json.loads(line) for line in f if line.strip()]
    ours_best = summary.get("best_ransac_th", summary.get("ransac_th"))
    # Per pair, robust estimates are compared at the reference's reported
    # threshold (ours may report another one: a summary difference).
    search = ref.get("ransac_threshold_search") or [{}]
    ref_best = search[0].get("best_threshold", ours_best)
    flat = [flatten(p, ref_best) for p in pairs]
    for f in flat:
        for ref_key, our_key in ALIASES.items():
            if our_key in f:
                f.setdefault(ref_key, f[our_key])
    for ref_key, our_key in ALIASES.items():
        if our_key in summary:
            summary.setdefault(ref_key, summary[our_key])
    per = ref["per_pair_results"]
    n = len(per["num_matches"])
    rows, problems, fatal = [], [], False
    if len(pairs) != n:
        fatal = True
        problems.append("%d pairs here, %d in the reference" % (len(pairs), n))
        n = min(n, len(pairs))
    keys = [k for k in per if k not in ("names", "scenes") and all(k in f for f in flat)]
    eq_kp = eq_m = 0
    for i in range(n):
        kp, m = num(flat[i]["num_keypoints"]), num(flat[i]["num_matches"])
        rkp, rm = num(per["num_keypoints"][i]), num(per["num_matches"][i])
        eq_kp += kp == rkp
        eq_m += m == rm
        diffs = []
        for k in keys:
            a, b = num(flat[i][k]), num(per[k][i])
            tol = 0 if k.startswith("num_") else 1e-4 * max(1.0, abs(b))
            if not same(a, b, tol):
                diffs.append("%s %.6g/%.6g" % (k, a, b))
        rows.append((i, kp, rkp, m, rm, diffs))
    sdiff = []
    for k, v in ref["summary"].items():
        if k in summary and isinstance(summary[k], (int, float, type(None))):
            a, b = num(summary[k]), num(v)
            if not same(a, b, SUMMARY_TOL):
                sdiff.append((k, a, b))
    if ours_best is not None and ref_best is not None and float(ours_best) != float(ref_best):
        problems.append("reported RANSAC threshold %g here, %g in the reference (per-pair values "
                        "compared at %g)" % (float(ours_best), float(ref_best), float(ref_best)))
    return dict(n=n, eq_kp=eq_kp, eq_m=eq_m, rows=rows, sdiff=sdiff, problems=problems, fatal=fatal,
                compared=keys, summary_keys=[k for k in ref["summary"] if k in summary])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--citymatch", default="build/citymatch")
    ap.add_argument("--shared", default="../shared")
    ap.add_argument("--work", required=True, help="folder of the eval outputs")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--rerun", action="store_true", help="rerun evals whose results exist")
    ap.add_argument("--only", default="", help="comma list of datasets (hpatches,megadepth1500,tum)")
    ap.add_argument("--check", action="store_true")
    ap.add_argument("--verbose", action="store_true", help="every pair, not only differing ones")
    ap.add_argument("extra", nargs="*", help="after --: extra eval arguments")
    args = ap.parse_args()
    with open(os.path.join(args.shared, "reference", "seed_pipeline_results.json")) as f:
        reference = json.load(f)["results"]
    failed = False
    table = []
    for ref_key, sub, data, extra in DATASETS:
        if args.only and sub not in args.only.split(","):
            continue
        for method, ref_method in METHODS:
            out = os.path.join(args.work, "%s_%s" % (sub, method))
            run_eval(args, ref_key, sub, data, extra, method, out)
            c = compare(reference[ref_key][ref_method], out)
            print("\n== %s %s: %d/%d pairs equal keypoints, %d/%d equal matches" %
                  (ref_key, method, c["eq_kp"], c["n"], c["eq_m"], c["n"]))
            print("   per-pair values compared: %s" % ", ".join(c["compared"]))
            for p in c["problems"]:
                print("   note:", p)
            print("   %4s %10s %10s %7s %7s  %s" % ("pair", "kp", "kp ref", "m", "m ref", "other differences (ours/ref)"))
            for i, kp, rkp, m, rm, diffs in c["rows"]:
                if args.verbose or kp != rkp or m != rm or diffs:
                    print("   %4d %10.1f %10.1f %7d %7d  %s" % (i, kp, rkp, m, rm, "; ".join(diffs)))
            if c["sdiff"]:
                for k, a, b in c["sdiff"]:
                    print("   summary %-24s %.6g vs %.6g (delta %+.4g)" % (k, a, b, a - b))
            else:
                print("   summary: all %d shared values within %g" % (len(c["summary_keys"]), SUMMARY_TOL))
            bad = c["fatal"] or c["eq_kp"] != c["n"] or c["eq_m"] != c["n"] or c["sdiff"]
            failed = failed or bool(bad)
            table.append((ref_key, method, c["eq_kp"], c["eq_m"], c["n"], len(c["sdiff"]),
                          max([abs(a - b) for _, a, b in c["sdiff"] if not (math.isnan(a - b))] or [0.0])))
    print("\n%-22s %-11s %9s %9s %14s %10s" % ("dataset", "method", "eq kp", "eq match", "summary >1e-3", "max delta"))
    for ds, m, ek, em, n, ns, md in table:
        print("%-22s %-11s %5d/%-3d %5d/%-3d %14d %10.4g" % (ds, m, ek, n, em, n, ns, md))
    if args.check and failed:
        sys.exit(1)


if __name__ == "__main__":
    main()
