"""`validate` time against rig size: it must grow about linearly, like building the rig.

    python benchmarks/bench_validate.py [--runs 1] [--pairs 0,15,57]

Builds a default biped and bipeds with extra pairs of arms on the chest (`usdrig widgets
add w.usda arm --side L --parent chest_C`, 16 joints a pair: about 90, 330 and 1,000
joints by default), then prints for each the build time (the baseline, measured in the
same run on the same rig, median of 3), the validate time (median of --runs, in-process, evaluator
compiled beforehand), their ratio and the time per joint. Linear scaling means the ratio
validate/build stays about the same from size to size (building is linear in the rig's
size); between the two largest rigs it also prints the growth exponent
log(t2/t1)/log(n2/n1), near 1 for linear, 2 for quadratic. Targets: the ratio grows at
most x1.5 from ~330 to ~1,000 joints, and a 1,000-joint rig validates under 15 s (issue 18).
It also times validate without the behaviour rules (usdrig/behaviour.py) in the same run,
so the difference is what they cost, and their share of the rest of validate: well under a
second on the biped, growing linearly (issue 13); the default quadruped is measured the same
way after the bipeds (--quadruped 0 leaves it out).
"""
from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from pathlib import Path

BUILDS = 3  # the baseline is the median of this many builds of the same rig

def many_armed_biped(folder: Path, pairs: int) -> Path:
    """A biped widget layer with `pairs` extra pairs of arms on the chest."""
    from usdrig.widgets import add_part, init

    folder.mkdir(parents=True, exist_ok=True)
    init(folder / "w.usda", "biped")
    for _ in range(pairs):
        add_part(folder / "w.usda", "arm", "L", "chest_C")
    return folder / "w.usda"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=1)
    parser.add_argument("--pairs", default="0,15,57", help="extra arm pairs of each rig, comma separated")
    parser.add_argument("--quadruped", type=int, default=1, help="1: also the default quadruped")
    args = parser.parse_args()
    import usdrig  # noqa: F401  (registers the schema first)
    from usdrig.behaviour import RULES as BEHAVIOUR
    from usdrig.build import build
    from usdrig.validate import RULES, validate
    from usdrig.widgets import init

    structural = [rule for rule in RULES if rule not in BEHAVIOUR]

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        rigs = [(f"biped+{p}", many_armed_biped(Path(tmp) / f"pairs{p}", int(p))) for p in args.pairs.split(",")]
        if args.quadruped:
            (Path(tmp) / "quadruped").mkdir()
            init(Path(tmp) / "quadruped" / "w.usda", "quadruped")
            rigs.append(("quadruped", Path(tmp) / "quadruped" / "w.usda"))
        for label, widgets in rigs:
            rig = widgets.with_name("rig.usda")
            builds = []
            for _ in range(BUILDS):
                start = time.perf_counter()
                joints = len(build(widgets, rig).plan.joints)
                builds.append(time.perf_counter() - start)
            built = statistics.median(builds)
            if not rows:
                validate(rig)  # warm-up: loads (or compiles) the evaluator's kernels
            times, without = [], []
            for _ in range(args.runs):  # alternating, so load that drifts touches both alike
                start = time.perf_counter()
                report = validate(rig)
                times.append(time.perf_counter() - start)
                start = time.perf_counter()
                validate(rig, structural)
                without.append(time.perf_counter() - start)
            if report.counts()["error"]:
                raise SystemExit(f"{rig}: validate found errors: {report.findings[:3]}")
            took = statistics.median(times)
            rest = statistics.median(without)
            behaviour = took - rest
            if label != "quadruped":
                rows.append((joints, built, took))
            print(f"{label:10s} {joints:5d} joints  build (baseline) {built:6.2f} s  validate {took:6.2f} s  "
                  f"= {took / built:5.1f} x build  {took / joints * 1e3:6.2f} ms/joint  "
                  f"(behaviour rules {behaviour:5.2f} s = x{behaviour / rest:4.2f} the other rules' "
                  f"{rest:5.2f} s, {behaviour / joints * 1e3:5.2f} ms/joint)", flush=True)
    if len(rows) >= 2:
        (n1, b1, t1), (n2, b2, t2) = rows[-2], rows[-1]
        print(f"{n1} -> {n2} joints (x{n2 / n1:.2f}): validate x{t2 / t1:.2f} (exponent "
              f"{math.log(t2 / t1) / math.log(n2 / n1):.2f}), build x{b2 / b1:.2f}; validate/build ratio "
              f"x{(t2 / b2) / (t1 / b1):.2f}")
    print("target: the validate/build ratio grows at most x1.5 from ~330 to ~1,000 joints (linear: x1, "
          "quadratic: x3); a 1,000-joint rig under 15 s; the behaviour rules well under 1 s on the biped")


if __name__ == "__main__":
    main()
