#!/usr/bin/env python3
"""Speed of two dem builds on the same scene, measured in one run: `dem bench --no-large` of
each build, alternately (the order swapped every round), so that both share the machine's
load. Prints, per case, the median particle-steps/s of each build over the rounds and the
ratio candidate / baseline with the spread of the per-round ratios.

  /usr/bin/python3 tools/bench_builds.py --baseline OLD/dem --candidate build/tools/dem [--rounds 8]
"""
import argparse
import re
import statistics
import subprocess
import sys


def bench(binary, extra):
    out = subprocess.run([binary, "bench", "--no-large", *extra], check=True, capture_output=True, text=True).stdout
    cases = {}
    for line in out.splitlines():
        m = re.match(r"^(paper scene \(JKR agglomerate\)|paper bed, agglomerate not cohesive)\s+\d+\s+(\S+)\s+(\S+)", line)
        if m:
            cases[m.group(1)] = (float(m.group(2)), float(m.group(3)))
    if not cases:
        sys.exit(f"no bench figures in the output of {binary}:\n{out}")
    return cases


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--baseline", required=True)
    ap.add_argument("--candidate", required=True)
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("bench_args", nargs="*", help="passed to dem bench (after --)")
    args = ap.parse_args()
    runs = {"baseline": [], "candidate": []}
    for r in range(args.rounds):
        order = ["baseline", "candidate"] if r % 2 == 0 else ["candidate", "baseline"]
        for which in order:
            runs[which].append(bench(getattr(args, which), args.bench_args))
    print(f"{args.rounds} rounds of `dem bench --no-large {' '.join(args.bench_args)}`, builds alternating")
    print(f"{'case':40s} {'baseline':>10s} {'candidate':>10s} {'ratio':>7s} {'ratios min-max':>15s}  (median p-steps/s)")
    for case in runs["baseline"][0]:
        base = [x[case][0] for x in runs["baseline"]]
        cand = [x[case][0] for x in runs["candidate"]]
        ratios = [c / b for b, c in zip(base, cand)]
        ratio = statistics.median(cand) / statistics.median(base)
        print(f"{case:40s} {statistics.median(base):10.3g} {statistics.median(cand):10.3g} {ratio:7.3f} "
              f"{min(ratios):7.3f}-{max(ratios):.3f}")
        bb = max(x[case][1] for x in runs["baseline"])
        bc = max(x[case][1] for x in runs["candidate"])
        print(f"{'  best window over all rounds':40s} {bb:10.3g} {bc:10.3g} {bc / bb:7.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
