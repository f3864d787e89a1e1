"""Clip sampling and quaternion curves.

- A rig-sized clip (1,000 channels, 20-60 keys each, per-channel key times; quaternion slerp / squad / KKS,
  vec3 and scalar floats of several kinds, booleans and enums; all four extrapolation modes) sampled at one time
  and at many times: animkit's packed sampler (numpy and numba) vs a Python loop calling each channel's spline.
- Slerp on 1e3 keys at 1e5 random times vs ``scipy.spatial.transform.Slerp``; squad / KKS B-spline vs scipy's
  ``RotationSpline`` (a C2 rotation spline) on the same queries.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, RotationSpline, Slerp

from _common import Row, best_time
from animkit.animation import Channel, Clip
from animkit.backend import numba_available
from animkit.splines.rotation import make_rotation


def rig_clip(n_channels: int = 1000, kmin: int = 20, kmax: int = 60, seed: int = 7) -> Clip:
    """A synthetic rig clip: 40% quaternion, 30% vec3, 20% scalar, 10% bool/enum channels."""
    rng = np.random.default_rng(seed)
    modes = ["hold", "linear", "cycle", "ping-pong"]
    float_kinds = ["linear", "catmull-rom", "natural", "monotone", "step", "tcb"]
    quat_kinds = ["linear", "linear", "squad", "bspline"]
    chans = []
    for c in range(n_channels):
        n = int(rng.integers(kmin, kmax + 1))
        t = np.cumsum(rng.uniform(0.02, 0.08, n))
        t = t - t[0] + rng.uniform(0.0, 0.2)
        mode = modes[c % 4]
        r = c % 10
        if r < 4:
            q = Rotation.random(n, rng=rng).as_quat()
            chans.append(Channel(f"bones/b{c}/rotation", t, q, quat_kinds[c % 4], extrapolate=mode))
        elif r < 7:
            chans.append(Channel(f"bones/b{c}/translation", t, rng.normal(size=(n, 3)), float_kinds[c % 6],
                                 extrapolate=mode))
        elif r < 9:
            chans.append(Channel(f"lights/l{c}/intensity", t, rng.normal(size=n), float_kinds[c % 6],
                                 extrapolate=mode))
        elif c % 20 == 9:
            chans.append(Channel(f"nodes/n{c}/visible", t, rng.random(n) > 0.5, extrapolate=mode))
        else:
            chans.append(Channel(f"nodes/n{c}/state", t, rng.choice(["idle", "walk", "run"], n), extrapolate=mode))
    return Clip("rig", None, chans)


def _loop(clip: Clip, t: np.ndarray) -> list[np.ndarray]:
    return [ch.spline(t) for ch in clip.channels]


def run(quick: bool = False) -> list[Row]:
    rows: list[Row] = []
    # machine-load context: the numpy clip path at one frame is ~150 small array operations
    xa, xb = np.random.default_rng(0).random((2, 1000))
    base = best_time(lambda: xa + xb, repeat=300)
    rows.append(Row("context: one numpy add of 1000 floats", base * 1e6, "us", target="~0.6 us on an idle machine"))
    n_ch = 200 if quick else 1000
    clip = rig_clip(n_ch)
    # one-frame calls are short: time each call alone and keep the best of many (robust on a busy machine)
    rep = 30 if quick else 300
    t1 = np.array([0.9])
    loop1 = best_time(lambda: _loop(clip, t1), repeat=3 if quick else 5)
    for be in ["numpy", *(["numba"] if numba_available() else [])]:
        clip.sample_packed(t1, backend=be)  # build tables / compile
        dt = best_time(lambda be=be: clip.sample_packed(0.9, backend=be), repeat=rep)
        rows.append(Row(f"clip {n_ch} ch, 1 frame, sample_packed ({be})", dt * 1e6, "us/frame",
                        "loop over channel splines", loop1 * 1e6, target="<= 150 us/frame"))
    dt = best_time(lambda: clip.sample(0.9), repeat=rep)
    rows.append(Row(f"clip {n_ch} ch, 1 frame, sample() mapping (auto)", dt * 1e6, "us/frame",
                    "loop over channel splines", loop1 * 1e6))
    dt = best_time(lambda: dict(clip.sample(0.9)), repeat=max(rep // 10, 5))
    rows.append(Row(f"clip {n_ch} ch, 1 frame, dict(sample()) all paths", dt * 1e6, "us/frame",
                    "loop over channel splines", loop1 * 1e6))
    F = 100 if quick else 1000
    tf = np.linspace(-0.5, 3.5, F)
    loopF = best_time(lambda: _loop(clip, tf), repeat=3)
    for be in ["numpy", *(["numba"] if numba_available() else [])]:
        dt = best_time(lambda be=be: clip.sample_packed(tf, backend=be), repeat=3 if quick else 5)
        rows.append(Row(f"clip {n_ch} ch, {F} frames, sample_packed ({be})", dt / F * 1e6, "us/frame",
                        "loop over channel splines", loopF / F * 1e6))

    # quaternion curves vs scipy
    rng = np.random.default_rng(3)
    n_keys, n_q = (1000, 20_000) if quick else (1000, 100_000)
    times = np.cumsum(rng.uniform(0.5, 1.5, n_keys))
    quats = Rotation.random(n_keys, rng=rng)
    tq = rng.uniform(times[0], times[-1], n_q)
    ours = make_rotation("slerp", times, quats.as_quat())
    ref = Slerp(times, quats)
    a = best_time(lambda: ours(tq), repeat=3 if quick else 5)
    b = best_time(lambda: ref(tq), repeat=3 if quick else 5)
    rows.append(Row(f"slerp {n_keys} keys, {n_q} random times", n_q / a / 1e6, "M evals/s", "scipy Slerp",
                    n_q / b / 1e6, higher_is_better=True, target=">= 5x scipy"))
    rs = RotationSpline(times, quats)
    c = best_time(lambda: rs(tq), repeat=3)
    for kind in ("squad", "bspline"):
        s = make_rotation(kind, times, quats.as_quat())
        d = best_time(lambda s=s: s(tq), repeat=3)
        rows.append(Row(f"{kind} {n_keys} keys, {n_q} random times", n_q / d / 1e6, "M evals/s",
                        "scipy RotationSpline (C2)", n_q / c / 1e6, higher_is_better=True))
    s = make_rotation("squad", times, quats.as_quat())
    d = best_time(lambda: s(tq, nu=1), repeat=3)
    c = best_time(lambda: rs(tq, 1), repeat=3)
    rows.append(Row("squad angular velocity (analytic)", n_q / d / 1e6, "M evals/s",
                    "scipy RotationSpline rate", n_q / c / 1e6, higher_is_better=True))
    return rows


if __name__ == "__main__":
    from _common import print_table

    print_table("clips", run(quick=False))
