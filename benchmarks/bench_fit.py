"""Fit accuracy against the artists' rigs, and fit speed.

    python benchmarks/bench_fit.py [--no-bind]

Accuracy: CesiumMan and the fox (tests/data, the repository's copies of ../shared/data)
fitted by `usdrig fit`; each anatomical role's distance to the artist's joint (the mapping
of roles to usdrig widgets is in benchmarks/_roles.py), in % of the character's height,
beside the shipped hand fits (tests/fits) as the baseline. Targets: mean <= 2.5 % and
max <= 6 % for CesiumMan, mean <= 3 % and max <= 8 % for the fox.

Bind agreement (unless --no-bind): fit + build + bind, the share of mesh points whose
strongest joint is the artist's, beside the same with the joints at the artist's positions
(doubtful roles left at the fit's; "strict": those moved too) and with the hand fit; per
artist role, how many of the points whose artist's strongest joint plays it each bind gives
another joint (where the gap to the strict figure lies); for the biped, the fit with its
ball joints moved along the foot (where the strict reading would be met).

Speed: the whole fit of the 3k-point CesiumMan and of a copy subdivided to 150k points (x64),
beside the time of reading the mesh (opening the stage, reading every mesh's arrays) as the
baseline, medians of interleaved runs in this process. Targets: < 2 s and < 15 s.
"""
from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

import _roles  # noqa: E402
import numpy as np  # noqa: E402

TARGETS = {"cesiumman": (2.5, 6.0), "fox": (3.0, 8.0)}


def accuracy(folder: Path, bind: bool) -> None:
    for name in ("cesiumman", "fox"):
        t = _roles.truth(name)
        fitted = _roles.fitted_layer(folder, name)
        hand = _roles.hand_fit_layer(folder, name)
        ours, theirs = _roles.role_errors(fitted, t), _roles.role_errors(hand, t)
        print(f"\n{name} ({t.height:g} units tall; % of height)")
        print(f"  {'role':18} {'widget':14} {'fit':>6} {'hand fit':>9}")
        for (role, widget, e), (_, _, h) in zip(ours, theirs):
            print(f"  {role:18} {widget:14} {e:6.1f} {h:9.1f}")
        (mean, worst), (hmean, hworst) = _roles.summary(ours), _roles.summary(theirs)
        target = TARGETS[name]
        print(f"  {'mean':33} {mean:6.2f} {hmean:9.2f}   target <= {target[0]}")
        print(f"  {'max':33} {worst:6.2f} {hworst:9.2f}   target <= {target[1]}")
        if bind:
            agreement(folder, name, t, fitted, hand)


def agreement(folder: Path, name: str, t, fitted: Path, hand: Path) -> None:
    """The bind agreement of the fit, the artist's joints (strict: the doubtful roles too) and
    the hand fit; where each misses (per artist role, the points whose artist's strongest joint
    plays it); and for a biped the strict reading with the fit's ball moved along the foot."""
    theirs = _roles.artist_strongest(t)
    bound = {"fit": _roles.bound(folder, fitted, t), "artist": _roles.bound(folder, fitted, t, artist=True),
             "strict": _roles.bound(folder, fitted, t, artist=True, strict=True)}
    share = {k: 100.0 * float(np.mean(v == theirs)) for k, v in bound.items()}
    by_hand = 100.0 * float(np.mean(_roles.bound(folder, hand, t) == theirs))
    print(f"  strongest-joint agreement: fit {share['fit']:.1f} %, artist's joints {share['artist']:.1f} % "
          f"(strict {share['strict']:.1f} %), hand fit {by_hand:.1f} %   target: fit >= artist's - 2")
    print(f"  points missed, by the artist's strongest joint's role ({len(theirs)} points):")
    print(f"    {'role':18} {'points':>6} {'fit':>5} {'artist':>7} {'strict':>7} {'fit - strict':>13}")
    for role, points, missed in _roles.misses_by_role(t, **bound):
        gap = 100.0 * (missed["fit"] - missed["strict"]) / len(theirs)
        print(f"    {role:18} {points:6d} {missed['fit']:5d} {missed['artist']:7d} {missed['strict']:7d} "
              f"{gap:+10.2f} pts")
    if t.plan == "biped":
        ball_sweep(folder, t, fitted, share["strict"])


def ball_sweep(folder: Path, t, fitted: Path, strict: float) -> None:
    """The fit with its ball joints moved along the foot (heel to toe tip of the mesh's foot
    below the ankle, forward +Z: the shared biped's frame), everything else as fitted."""
    from pxr import Usd, UsdGeom

    from usdrig.widgets import read

    stage = Usd.Stage.Open(str(_roles.DATA / f"{t.name}_body.usda"))
    points = np.concatenate([np.array(UsdGeom.Mesh(p).GetPointsAttr().Get(), float)
                             for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)])
    pos = _roles.widget_positions_in_truth_frame(fitted, t)
    inverse = np.linalg.inv(_roles._layer_to_mesh(read(fitted), t))
    foot = {s: points[(sign * points[:, 0] > 0) & (points[:, 1] < pos[f"ankle_{s}"][1])]
            for s, sign in (("L", 1.0), ("R", -1.0))}
    ends = {s: (f[:, 2].min(), f[:, 2].max()) for s, f in foot.items()}
    at = {s: (pos[f"ball_{s}"][2] - a) / (b - a) for s, (a, b) in ends.items()}
    artist = {s: (t.joints[j][2] - ends[s][0]) / (ends[s][1] - ends[s][0])
              for j, r in t.roles.items() for s in "LR" if r == f"ball_{s}"}
    print(f"  the ball along the foot (fit's at {100 * at['L']:.0f} % from the heel, the artist's at "
          f"{100 * artist['L']:.0f} %), everything else as fitted; strict target >= {strict - 2.0:.1f} %:")
    theirs = _roles.artist_strongest(t)
    for share in (0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75):
        moves = {}
        for s, (a, b) in ends.items():
            p = pos[f"ball_{s}"].copy()
            p[2] = a + share * (b - a)
            moves[f"ball_{s}"] = [float(v) for v in (np.append(p, 1.0) @ inverse)[:3]]
        got = 100.0 * float(np.mean(_roles.bound(folder, fitted, t, moves=moves, tag=f".ball{share:g}") == theirs))
        print(f"    ball at {100 * share:3.0f} %: {got:5.1f} %  {'meets' if got >= strict - 2.0 else 'misses'}")


def speed(folder: Path, runs: int = 3) -> None:
    from usdrig.fit.command import fit
    from usdrig.fit.meshes import read_meshes
    from usdrig.widgets import init

    from bench_bind import subdivided  # CesiumMan's seams merged, each triangle split in four per level

    cases = [("cesiumman", _roles.DATA / "cesiumman_body.usda"),
             ("cesiumman x64", subdivided(_roles.DATA / "cesiumman_body.usda", 3, folder / "sub.usda"))]
    print(f"\n{'mesh':22} {'points':>8} {'read s':>8} {'fit s':>8} {'ratio':>7}   target")
    for (name, mesh), target in zip(cases, (2.0, 15.0)):
        layer = folder / f"speed_{name.replace(' ', '_')}.usda"
        init(layer, "biped")
        points = read_meshes(str(mesh)).points
        reads, fits = [], []
        for _ in range(runs):
            start = time.perf_counter()
            read_meshes(str(mesh))
            reads.append(time.perf_counter() - start)
            start = time.perf_counter()
            fit(layer, mesh)
            fits.append(time.perf_counter() - start)
        r, f = statistics.median(reads), statistics.median(fits)
        print(f"{name:22} {points:8d} {r:8.3f} {f:8.3f} {f / r:7.1f}   < {target:g} s")


def main() -> None:
    import usdrig  # noqa: F401  (registers the schema)

    with tempfile.TemporaryDirectory() as tmp:
        accuracy(Path(tmp), bind="--no-bind" not in sys.argv)
        speed(Path(tmp))


if __name__ == "__main__":
    main()
