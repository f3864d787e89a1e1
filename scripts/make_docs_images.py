"""Regenerate the pictures under docs/images/ by running the demo and the spline plots.

Usage::

    python scripts/make_docs_images.py [--out docs/images]

Writes ``demo.gif`` (the demo preview, small), ``demo_strip.png`` (the five key frames side by side),
``demo_curves.png`` (keyed channels with keys and derivatives), ``demo_weights.png`` (capsule weights of the
left forearm as a heat map), ``splines_compare.png`` (linear vs natural vs Catmull-Rom vs B-spline on the same
keys) and ``mocap_walk.png`` (the CMU walk cmu_02_01 retargeted onto the humanoid, ``animkit demo --mocap``).  Needs the ``viz`` extra (matplotlib, Pillow).  Keep the total small (< 1 MB): the sizes below are chosen
for that.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "images")
    args = ap.parse_args(argv)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)

    from PIL import Image

    from animkit.demo import run_demo
    from animkit.splines.plot import plot_splines

    with tempfile.TemporaryDirectory() as tmp:
        res = run_demo(tmp, frames=36, fps=18, size=(320, 240), progress=False)
        shutil.copy(res.files["gif"], out / "demo.gif")
        shutil.copy(res.files["curves"], out / "demo_curves.png")
        shutil.copy(res.files["weights"], out / "demo_weights.png")
        with Image.open(res.files["gif"]) as im:
            tiles = []
            for k in np.atleast_1d(res.key_frames).astype(int):
                im.seek(int(k))
                tiles.append(im.convert("RGB").crop((40, 0, 280, 240)))
        strip = Image.new("RGB", (240 * len(tiles), 240))
        for i, tile in enumerate(tiles):
            strip.paste(tile, (240 * i, 0))
        strip.save(out / "demo_strip.png", optimize=True)
        print(res.summary)
    from animkit.demo.mocap import run_mocap_demo

    with tempfile.TemporaryDirectory() as tmp:
        walk = ROOT / "tests" / "data" / "bvh" / "cmu_02_01.bvh"
        res = run_mocap_demo(walk, tmp, fps=24, size=(240, 240), progress=False)
        with Image.open(res.files["gif"]) as im:
            tiles = []
            for k in (8, 17, 26, 35, 44, 53):  # past the clip's first frame (the calibration T-pose)
                im.seek(k)
                tiles.append(im.convert("RGB").crop((50, 0, 190, 240)))
        strip = Image.new("RGB", (140 * len(tiles), 240))
        for i, tile in enumerate(tiles):
            strip.paste(tile, (140 * i, 0))
        strip.save(out / "mocap_walk.png", optimize=True)
    t = np.array([0.0, 0.6, 1.1, 2.0, 2.4, 3.3, 4.0])
    v = np.array([0.0, 1.0, 0.3, 0.8, -0.6, 0.2, 0.0])
    plot_splines(["linear", "natural", "catmull-rom", "bspline"], t, v, out=out / "splines_compare.png")
    total = 0
    for p in sorted(out.iterdir()):
        total += p.stat().st_size
        print(f"{p.relative_to(ROOT) if p.is_relative_to(ROOT) else p}  {p.stat().st_size / 1024:.0f} KB")
    print(f"total {total / 1024:.0f} KB")
    return 0 if total < 1 << 20 else 1


if __name__ == "__main__":
    sys.exit(main())
