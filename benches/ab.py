#!/usr/bin/env python3
"""Whole renders A/B on a noisy machine: two or more radiant commands, alternated round by round.

    benches/ab.py [--rounds 21] [--scene SCENE] [--resolution 256x256] [--spp 64] [--threads 2] \\
        NAME "BINARY [FLAGS...]" NAME "BINARY [FLAGS...]" ...

Each round renders every command once, starting one command later than the round before (so
no command always runs first or last), and reads the render's own time from what radiant prints
("N spp in S s (R M samples/s"), which leaves out loading the scene and writing the files. On a
shared host whose speed drifts by tens of percent within minutes, a ratio taken within a round
is far steadier than either command's own rates, so the summary is, for each command against
the first: the median of the per-round ratios of samples/s, a distribution-free 95% interval
for that median (order statistics of the binomial distribution of signs), and the sign test's
two-sided p-value against "no difference". Standard library only. Not part of CI.
"""

import argparse
import math
import re
import statistics
import subprocess
import sys

RATE = re.compile(r" spp in ([0-9.]+) s \(([0-9.]+) M samples/s")


def median_interval(xs, level=0.95):
    """A distribution-free interval for the median of `xs`: [x_(k), x_(n+1-k)] with the largest
    k whose coverage under Binomial(n, 1/2) is at least `level`; None when n is too small."""
    n = len(xs)
    s = sorted(xs)
    cdf = [0.0] * (n + 1)
    acc = 0.0
    for i in range(n + 1):
        acc += math.comb(n, i) / 2.0**n
        cdf[i] = acc
    best = None
    for k in range(1, n // 2 + 1):
        # P(x_(k) <= median <= x_(n+1-k)) = 1 - 2 P(Bin < k)
        if 1.0 - 2.0 * cdf[k - 1] >= level:
            best = k
    return None if best is None else (s[best - 1], s[n - best])


def sign_test(xs):
    """Two-sided sign test of median(xs) = 1 (ties dropped)."""
    above = sum(x > 1.0 for x in xs)
    below = sum(x < 1.0 for x in xs)
    n = above + below
    if n == 0:
        return 1.0
    k = min(above, below)
    p = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * p)


def render(cmd, args, out):
    argv = cmd.split()
    argv[1:1] = ["render"] + ([args.scene] if args.scene else [])
    argv += ["--resolution", args.resolution, "--spp", str(args.spp), "--threads", str(args.threads),
             "--checkpoint", "0", "-o", out + ".exr", "--png", out + ".png"]
    p = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    m = RATE.search(p.stderr)
    if p.returncode != 0 or not m:
        sys.exit("ab.py: %s failed (exit %d): %s" % (" ".join(argv), p.returncode, p.stderr.strip()))
    return float(m.group(2))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=21)
    ap.add_argument("--scene", default="", help="scene file (default: the built-in Cornell box)")
    ap.add_argument("--resolution", default="256x256")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", default="/tmp/radiant-ab", help="prefix of the images each render writes")
    ap.add_argument("pairs", nargs="+", help='NAME "BINARY [FLAGS...]" ...')
    args = ap.parse_args()
    if len(args.pairs) < 4 or len(args.pairs) % 2:
        ap.error('give at least two commands, each as NAME "BINARY [FLAGS...]"')
    names, cmds = args.pairs[0::2], args.pairs[1::2]
    if len(set(names)) != len(names):
        ap.error("the command names must differ")
    rates = {n: [] for n in names}
    for r in range(args.rounds):
        k = r % len(names)
        for i in list(range(k, len(names))) + list(range(k)):
            rates[names[i]].append(render(cmds[i], args, "%s-%s" % (args.out, names[i])))
        print("round %2d: %s" % (r, "  ".join("%s %.3f" % (n, rates[n][-1]) for n in names)), flush=True)
    print()
    for n in names:
        v = rates[n]
        print("%-12s median %.3f M samples/s (%.3f to %.3f)" % (n, statistics.median(v), min(v), max(v)))
    base = names[0]
    for n in names[1:]:
        ratios = [a / b for a, b in zip(rates[n], rates[base])]
        ci = median_interval(ratios)
        ci_text = "95%% interval %.3f to %.3f" % ci if ci else "too few rounds for a 95% interval"
        print("%s / %s: paired median %.3f, %s, sign test p = %.3g (%d rounds)"
              % (n, base, statistics.median(ratios), ci_text, sign_test(ratios), len(ratios)))


if __name__ == "__main__":
    main()
