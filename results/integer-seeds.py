"""Paired differences to f32 over the evaluation seeds of results/integer-seeds.sh's CSV.

For each body and each export: the mean return over the seeds that have both it and f32, the
mean paired difference, its 95% interval (Student's t over the seeds) and the range of the
single seeds' differences, in return and in percent of f32's mean; then how far one seed's
100-episode mean strays from the policy's mean over all seeds.

    python3 results/integer-seeds.py runs/integer-seeds/returns.csv
"""

import csv
import math
import sys
from statistics import mean, stdev

# Two-sided 95% quantiles of Student's t for 1 to 60 degrees of freedom (beyond: 2.0).
T95 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
       2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
       2.060, 2.056, 2.052, 2.048, 2.045, 2.042] + [2.040, 2.037, 2.035, 2.032, 2.030, 2.028,
       2.026, 2.024, 2.023, 2.021, 2.020, 2.018, 2.017, 2.015, 2.014, 2.013, 2.012, 2.011,
       2.010, 2.009, 2.008, 2.007, 2.006, 2.005, 2.004, 2.003, 2.002, 2.002, 2.001, 2.000]


def main(path):
    rows = list(csv.DictReader(open(path)))
    ret = {(r["body"], r["policy"], r["seed"]): float(r["mean_return"]) for r in rows}
    print("| body | export | seeds | f32 | export | difference | 95% interval | one seed's difference, range |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for body in ["hopper", "walker"]:
        for kind in ["w8", "int"]:
            seeds = [s for (b, k, s) in ret if b == body and k == kind and (body, "f32", s) in ret]
            if len(seeds) < 2:
                continue
            f = [ret[(body, "f32", s)] for s in seeds]
            q = [ret[(body, kind, s)] for s in seeds]
            d = [b - a for a, b in zip(f, q)]
            n = len(d)
            half = T95[min(n - 1, len(T95)) - 1] * stdev(d) / math.sqrt(n)
            fm = mean(f)
            pct = lambda v: 100.0 * v / fm
            print(f"| {body} | {kind} | {n} | {fm:.1f} | {mean(q):.1f} | {mean(d):+.1f} ({pct(mean(d)):+.1f}%) "
                  f"| {pct(mean(d) - half):+.1f}% to {pct(mean(d) + half):+.1f}% "
                  f"| {pct(min(d)):+.1f}% to {pct(max(d)):+.1f}% |")
    print()
    print("One seed's 100-episode mean, as a share of the policy's mean over all its seeds:")
    for body in ["hopper", "walker"]:
        for kind in ["f32", "w8", "int"]:
            r = [v for (b, k, _), v in ret.items() if b == body and k == kind]
            if r:
                m = mean(r)
                print(f"- {body} {kind}: {len(r)} seeds, {100 * (min(r) / m - 1):+.1f}% to {100 * (max(r) / m - 1):+.1f}%")


if __name__ == "__main__":
    main(sys.argv[1])
