"""Evaluator speed: one full-biped pose and 1,000 frames at once, against plain numpy FK.

    python benchmarks/bench_eval.py [--runs 7]

Measured through the public API, usdrig.Evaluator, as a pipeline calls it (the rig
loaded once, then evaluated again and again).

The baseline, measured in the same run, is forward kinematics of the same skeleton in
plain numpy (each joint's local times its parent's world, batched over frames the same
way). Targets: one pose under 1 ms; the 1,000-frame batch under 50 us per frame. The
batch is what baking runs (joints only), measured with every core the evaluator may use
(USDRIG_THREADS) and with one, and once more with every control's world (control_worlds()).
Each single pose is at a new time, so nothing is served from a previous call. For
comparison it also prints one pose through the one-shot usdrig.evaluate(stage, times),
which loads the rig on every call.
"""
from __future__ import annotations

import argparse
import gc
import itertools
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


JOINT_OPERATORS = ("UsdrigFkDriver", "UsdrigTwoBoneIk", "UsdrigSplineIk", "UsdrigTwistDistribution")


def median_seconds(fn, runs: int) -> float:
    """Median wall time of fn after one warm-up call; the garbage collector is paused while
    timing, as timeit does, so a collection of the stage's Python objects does not land
    in one sample."""
    fn()
    gc.collect()
    gc.disable()
    try:
        times = []
        for _ in range(runs):
            start = time.perf_counter()
            fn()
            times.append(time.perf_counter() - start)
    finally:
        gc.enable()
    return statistics.median(times)


def skeleton_rest(stage):
    """(rest locals (n, 4, 4), parent indices) of the stage's Skeleton, read through pxr."""
    from pxr import UsdSkel

    skel = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    tokens = skel.GetJointsAttr().Get()
    topology = UsdSkel.Topology(tokens)
    rest = np.array([np.array(m) for m in skel.GetRestTransformsAttr().Get()], float)
    return rest, np.array([topology.GetParent(i) for i in range(len(tokens))])


def plain_fk(rest_local: np.ndarray, parents: np.ndarray, frames: int) -> np.ndarray:
    local = np.broadcast_to(rest_local, (frames,) + rest_local.shape)
    world = np.empty_like(local)
    for j, p in enumerate(parents):
        world[:, j] = local[:, j] if p < 0 else local[:, j] @ world[:, p]
    return world


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=7)
    runs = parser.parse_args().runs
    from _biped import default_biped, key_rotations
    from pxr import Usd

    import usdrig
    from usdrig.solve.evaluator import thread_count

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        stage = Usd.Stage.Open(str(default_biped(folder)))
        stage.SetEditTarget(stage.GetSessionLayer())
        frames = np.arange(1000, dtype=float)
        animated = key_rotations(stage, (0.0, 250.0, 500.0, 999.0), lambda t: (10 * np.sin(t), 5.0, -5.0))
        for name in ("settings_arm_L", "settings_arm_R"):
            prim = next(p for p in stage.Traverse() if p.GetName() == name)
            prim.GetAttribute("usdrig:attr:ikFk").Set(0.5)
        evaluator = usdrig.Evaluator(stage)
        rest_local, parents = skeleton_rest(stage)
        counts = (len(evaluator.joints), len(evaluator.controls),
                  sum(p.GetTypeName() in JOINT_OPERATORS for p in stage.Traverse()))
        pose_times = itertools.count(0.5, 7.25)
        pose = median_seconds(lambda: evaluator.evaluate([next(pose_times) % 1000.0]).joint_worlds(), runs)
        for _ in range(3):  # steady state: the allocator has seen these array sizes before
            evaluator.evaluate(frames).control_worlds()
            evaluator.evaluate(frames, controls=False)
        batch = median_seconds(lambda: evaluator.evaluate(frames, controls=False), max(3, runs // 2))
        with_controls = median_seconds(lambda: evaluator.evaluate(frames).control_worlds(), max(3, runs // 2))
        threads = thread_count()
        os.environ["USDRIG_THREADS"] = "1"
        serial = median_seconds(lambda: evaluator.evaluate(frames, controls=False), max(3, runs // 2))
        one_shot = median_seconds(lambda: usdrig.evaluate(stage, [next(pose_times) % 1000.0]), 3)
        fk_one = median_seconds(lambda: plain_fk(rest_local, parents, 1), runs)
        fk_batch = median_seconds(lambda: plain_fk(rest_local, parents, len(frames)), runs)
    print(f"biped: {counts[0]} joints, {counts[2]} joint operators, {counts[1]} controls, "
          f"{animated} animated rotation channels")
    print(f"one pose:     {pose * 1e6:9.1f} us   baseline plain FK {fk_one * 1e6:8.1f} us   "
          f"= {pose / fk_one:6.1f} x   (target < 1000 us)")
    print(f"one pose through usdrig.evaluate (loads the rig on every call): {one_shot * 1e3:.1f} ms")
    cores = f"{threads} thread{'s' if threads > 1 else ''}"
    for label, seconds in ((cores, batch), ("1 thread", serial), (f"{cores}, with every control's world", with_controls)):
        per_frame = seconds / len(frames)
        print(f"1000 frames:  {per_frame * 1e6:9.1f} us/frame   baseline plain FK {fk_batch / len(frames) * 1e6:6.2f} "
              f"us/frame   = {seconds / fk_batch:6.1f} x   (target < 50 us/frame; {label})")


if __name__ == "__main__":
    main()
