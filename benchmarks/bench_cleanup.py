"""Motion-capture cleanup on the CMU clips: noise removal, foot skate, keyframe reduction, speed.

* Noise: a clean take (the CMU walks 02_01, 131_01, 131_02; 02_01 without its T-pose frame) gets Gaussian jitter
  on every joint rotation (rotation vectors, scaled so joint positions move 0.5% of the body height RMS) plus 1%
  spike frames (three random joints turned 15-45 degrees).  ``clean --despike`` (6 Hz Butterworth) against the
  same 6 Hz zero-phase Butterworth run on the raw Euler-angle channels (what the issue says not to do), no
  despiking: RMS joint error to the clean take, in body heights.
* Foot skate: mean horizontal toe speed over every contact frame, raw take vs ``--feet`` (mm per frame, CMU units
  x 56.444; the target is < 0.25 mm/frame and at most a third of the raw figure).
* Reduction at 1% of the body height: keys kept and worst joint error of ``reduce`` vs the gltf-transform-style
  greedy per-channel decimation (``resample()``) at 1e-2 (the issue's) and 1e-4 (its default), same run.
* Speed, numpy backend: clean (filter + despike) and reduce of cmu_01_03 (4,510 frames, 31 joints); peers in the
  same run: the Euler-channel filtfilt and the greedy decimation.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import Row, best_time
from animkit.cleanup import body_height, clean, fix_foot_skate, greedy_decimate, reduce_motion
from animkit.io.bvh import read_bvh
from animkit.rig.motion import Motion, euler_from_quat_per_joint
from animkit.transforms import quat_exp, quat_from_axis_angle, quat_multiply

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data" / "bvh"
CMU_MM = 56.444


def _clip(name: str) -> Motion | None:
    for folder in (ROOT / "tests" / "data" / "bvh", SHARED):
        p = folder / name
        if p.exists():
            m = read_bvh(p).motion
            if "max" not in name:  # the Motionbuilder release starts with a T-pose frame
                m = m.take(np.arange(1, m.n_frames))
            return m
    return None


def _rms(a: Motion, b: Motion, h: float) -> float:
    pa = a.fk(backend="numpy").positions
    pb = b.fk(backend="numpy").positions
    return float(np.sqrt(np.mean(np.sum((pa - pb) ** 2, axis=-1)))) / h


def _noisy(m: Motion, rng: np.random.Generator, sigma: float, spikes: float) -> Motion:
    sk = m.skeleton
    q = m.quaternions()
    F, J = q.shape[:2]
    rot = sk.dof_mask.any(axis=-1)
    qn = quat_multiply(q, quat_exp(rng.normal(scale=sigma, size=(F, J, 3)) * rot[None, :, None]))
    for f in rng.choice(np.arange(2, F - 2), size=round(spikes * F), replace=False):
        js = rng.choice(np.flatnonzero(rot), size=3, replace=False)
        ax = rng.normal(size=(3, 3))
        ax /= np.linalg.norm(ax, axis=1, keepdims=True)
        qn[f, js] = quat_multiply(qn[f, js], quat_from_axis_angle(ax, np.deg2rad(rng.uniform(15, 45, 3))))
    return Motion(sk, euler_from_quat_per_joint(sk, qn, reference=m.rotations), m.translations, m.frame_time, m.name)


def _euler_filtfilt(m: Motion, cutoff: float = 6.0) -> Motion:
    """The naive peer: scipy's zero-phase Butterworth on the raw Euler-angle and translation channels."""
    from scipy.signal import butter, sosfiltfilt

    c = (np.sqrt(2) - 1) ** 0.25
    fd = m.fps / np.pi * np.arctan(np.tan(np.pi * cutoff / m.fps) / c)
    sos = butter(2, fd, fs=m.fps, output="sos")
    pad = min(m.n_frames - 1, round(3 * m.fps / cutoff))
    rot = sosfiltfilt(sos, m.rotations, axis=0, padlen=pad)
    tr = None if m.translations is None else sosfiltfilt(sos, m.translations, axis=0, padlen=pad)
    return Motion(m.skeleton, rot, tr, m.frame_time, m.name)


def _cpu(fn, repeat: int) -> float:
    """Best process (CPU) time of ``fn``: on this shared 2-core machine wall time also counts other jobs."""
    import time

    fn()
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def run(quick: bool = False) -> list[Row]:
    rows: list[Row] = []
    walks = ["cmu_02_01.bvh"] if quick else ["cmu_02_01.bvh", "cmu_131_01_max.bvh", "cmu_131_02_max.bvh"]
    for name in walks:
        m = _clip(name)
        if m is None:
            continue
        h = body_height(m.skeleton)
        # -- noise: 0.5% body height RMS jitter + 1% spike frames
        probe = _noisy(m, np.random.default_rng(0), 0.004, 0.0)
        sigma = 0.004 * 0.005 / _rms(probe, m, h)
        noisy = _noisy(m, np.random.default_rng(1), sigma, 0.01)
        before = _rms(noisy, m, h)
        after = _rms(clean(noisy, despike=True, backend="numpy").motion, m, h)
        peer = _rms(_euler_filtfilt(noisy), m, h)
        rows.append(Row(f"{name}: noise {100 * before:.2f}% BH RMS -> clean --despike", before / after,
                        "x less RMS joint error", "Euler-channel filtfilt", before / peer, True, ">= 3x"))
        # -- foot skate
        _, rep = fix_foot_skate(m, backend="numpy")
        k = m.frame_time * CMU_MM
        raw = float(np.mean(rep.contact_skate_before)) * k
        fixed = float(np.mean(rep.contact_skate_after)) * k
        rows.append(Row(f"{name}: foot skate in contacts (toe, mm/frame)", fixed, "mm/frame", "raw take", raw,
                        False, "< 0.25, <= raw / 3"))
        rows.append(Row(f"{name}: planted toes (toe on the ground), drift", rep.pin_error * CMU_MM, "mm",
                        target="~0"))
        # -- reduction at 1% of the body height, raw and after clean
        for label, mm in (("raw", m), ("cleaned", clean(m, backend="numpy").motion)):
            _, red = reduce_motion(mm, 0.01, backend="numpy")
            _, g2 = greedy_decimate(mm, 1e-2, backend="numpy")
            _, g4 = greedy_decimate(mm, 1e-4, backend="numpy")
            rows.append(Row(f"{name} {label}: keys kept, bound 1% BH", 100 * red.fraction, "% keys",
                            "greedy 1e-2 (keys)", 100 * g2.fraction, False, "<= 10%"))
            rows.append(Row(f"{name} {label}: worst joint error", 100 * red.worst_error_height, "% BH",
                            "greedy 1e-2 (error)", 100 * g2.worst_error_height, False, "<= 1%"))
            rows.append(Row(f"{name} {label}: keys kept vs greedy 1e-4", 100 * red.fraction, "% keys",
                            f"greedy 1e-4 (error {100 * g4.worst_error_height:.3f}% BH)", 100 * g4.fraction, False,
                            ""))
    # -- speed on a 4,500-frame, 31-joint clip, numpy
    big = _clip("cmu_01_03.bvh")
    if big is None:
        big = _clip("cmu_131_01_max.bvh")
        assert big is not None
        big = big.take(np.arange(4510) % big.n_frames)
    if quick:
        big = big.take(np.arange(1000))
    rep_n = 2 if quick else 5
    x = np.linspace(0, 10, 1_000_000)
    rows.append(Row("context: numpy sin of 1e6 floats (this machine, now)", 1e3 * best_time(lambda: np.sin(x),
                                                                                           repeat=rep_n), "ms",
                    target="machine speed now: compare runs"))
    cleaned = clean(big, backend="numpy").motion
    cases = [
        ("clean --despike", lambda: clean(big, despike=True, backend="numpy"),
         "Euler-channel filtfilt only", lambda: _euler_filtfilt(big)),
        ("reduce 1% BH (cleaned take)", lambda: reduce_motion(cleaned, 0.01, backend="numpy"),
         "greedy decimation 1e-2", lambda: greedy_decimate(cleaned, 1e-2, backend="numpy")),
        ("reduce 1% BH (raw, jittery take)", lambda: reduce_motion(big, 0.01, backend="numpy"), None, None),
        ("clean --feet (foot skate only)", lambda: fix_foot_skate(cleaned, backend="numpy"), None, None),
    ]
    size = f"{big.n_frames} frames x {big.skeleton.n_bones} joints"
    for label, fn, peer, peer_fn in cases:
        wall = best_time(fn, repeat=rep_n)
        pw = None if peer_fn is None else best_time(peer_fn, repeat=rep_n)
        rows.append(Row(f"{label}, {size}, wall", wall, "s", peer, pw, False, "well under 1 s"))
        pc = None if peer_fn is None else _cpu(peer_fn, rep_n)
        rows.append(Row(f"{label}, {size}, CPU", _cpu(fn, rep_n), "s", peer, pc, False, ""))
    return rows
