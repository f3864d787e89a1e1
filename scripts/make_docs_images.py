"""Regenerate the pictures under docs/images/ by running the demo and the spline plots.

Usage::

    python scripts/make_docs_images.py [--out docs/images]

Writes ``demo.gif`` (the demo preview, small), ``demo_strip.png`` (the five key frames side by side),
``demo_curves.png`` (keyed channels with keys and derivatives), ``demo_weights.png`` (capsule weights of the
left forearm as a heat map), ``splines_compare.png`` (linear vs natural vs Catmull-Rom vs B-spline on the same
keys), ``dynamics_framerate.png`` (the humanoid's ponytail swing sampled at 30 / 60 / 120 / 240 fps, spec and
sub-stepped spring bones) and ``mocap_walk.png`` (the CMU walk cmu_02_01 retargeted onto the humanoid, ``animkit
demo --mocap``).  Needs matplotlib and Pillow.  Keep the total small (< 1 MB): the sizes below are chosen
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
    _framerate_plot(out / "dynamics_framerate.png")
    total = 0
    for p in sorted(out.iterdir()):
        total += p.stat().st_size
        print(f"{p.relative_to(ROOT) if p.is_relative_to(ROOT) else p}  {p.stat().st_size / 1024:.0f} KB")
    print(f"total {total / 1024:.0f} KB")
    return 0 if total < 1 << 20 else 1


def _framerate_plot(path: Path) -> None:
    """The ponytail's tip bone angle under a head shake, sampled at four frame rates in both spring modes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from animkit.characters import default_character
    from animkit.dynamics import simulate_spring_bones
    from animkit.rig import forward_kinematics
    from animkit.transforms import quat_angle_between

    ch = default_character()
    sk = ch.skeleton
    head = sk.index("neck")

    def world(t):  # the neck turns and nods: a continuous source, evaluated wherever the simulation asks
        p = np.zeros((np.size(t), sk.n_bones, 3))
        p[:, head, 1] = 0.5 * np.sin(2 * np.pi * 0.9 * np.asarray(t)) * (np.asarray(t) < 1.2)
        p[:, head, 0] = 0.25 * np.sin(2 * np.pi * 1.4 * np.asarray(t)) * (np.asarray(t) < 1.2)
        return forward_kinematics(sk, p, backend="numpy").local_from_bone

    fig, axes = plt.subplots(1, 2, figsize=(8.4, 2.8), sharey=True)
    for ax, mode in zip(axes, ("spec", "substep")):
        for fps in (30, 60, 120, 240):
            ts = np.arange(0.0, 2.5 + 1e-9, 1 / fps)
            res = simulate_spring_bones(ch.springs, world, ts, mode=mode, preroll=1.0)
            ax.plot(ts, np.degrees(quat_angle_between(res.swing[:, -1], [0, 0, 0, 1.0])), lw=1.2, label=f"{fps} fps")
        ax.set_title("spec update (per frame)" if mode == "spec" else "sub-stepped (240 Hz clock)", fontsize=9)
        ax.set_xlabel("t [s]")
        ax.tick_params(labelsize=7)
    axes[0].set_ylabel("ponytail tip swing [deg]")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
