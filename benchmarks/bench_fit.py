"""Fit accuracy against the artists' rigs, and fit speed.

    python benchmarks/bench_fit.py [--no-bind]

Accuracy: CesiumMan and the fox (tests/data, the repository's copies of ../shared/data)
fitted by `usdrig fit`; each anatomical role's distance to the artist's joint (the mapping
of roles to usdrig widgets is in benchmarks/_roles.py), in % of the character's height,
beside the shipped hand fits (tests/fits) as the baseline. Targets: mean <= 2.5 % and
max <= 6 % for CesiumMan, mean <= 3 % and max <= 8 % for the fox.

Bind agreement (unless --no-bind): fit + build + bind, the share of mesh points whose
strongest joint is the artist's, beside the same with the joints at the artist's positions
(doubtful roles left at the fit's; "strict": those moved too) and with the hand fit.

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
            fit = _roles.agreement(folder, fitted, t)
            artist = _roles.agreement(folder, fitted, t, artist=True)
            strict = _roles.agreement(folder, fitted, t, artist=True, strict=True)
            by_hand = _roles.agreement(folder, hand, t)
            print(f"  strongest-joint agreement: fit {fit:.1f} %, artist's joints {artist:.1f} % "
                  f"(strict {strict:.1f} %), hand fit {by_hand:.1f} %   target: fit >= artist's - 2")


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
