"""Dynamics benchmarks (issue #16): XPBD cloth sub-steps and spring-bone chains, numpy against the compiled twin.

Cases:

* a 100 x 100 particle cloth (10,000 particles, 19,800 distance constraints, two pinned corners, gravity): wall
  time of one XPBD sub-step (predict, one Gauss-Seidel sweep over the coloured constraints, velocity update) with
  the numpy path and the numba kernel;
* 1,000 independent 8-bone spring chains (a batch of 1,000 systems, each hanging from a swaying anchor, one sphere
  collider), one second of motion: chains per second in the spec mode at 60 fps and in the sub-stepped mode at
  240 Hz (a "chain" = one chain simulated for one second of animation), numpy and numba.

Peers: no PyPI package runs VRM spring bones (three-vrm and UniVRM are JavaScript and C#).  For XPBD cloth,
``newton`` (NVIDIA's Warp-based engine, ``SolverXPBD``) is timed on the CPU device when it is installed; it is a
GPU-first engine, so its CPU figure is indicative only.
"""

from __future__ import annotations

import time

import numpy as np

from _common import Row
from animkit import backend
from animkit.dynamics import (
    ColliderGroup,
    Gravity,
    ParticleSystem,
    Pin,
    SpringBones,
    SpringChain,
    SpringCollider,
    cloth_grid,
    simulate_spring_bones,
)
from animkit.rig import Skeleton, forward_kinematics


def _best(fn, rounds: int) -> float:
    fn()
    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _cloth_rows(quick: bool) -> list[Row]:
    n = 40 if quick else 100
    pos, dc = cloth_grid(n, n, 0.01)
    system = ParticleSystem(np.full(len(pos), 1e-3), [Gravity()], [Pin([0, n - 1]), dc])
    state = system.state(pos)
    sub = 10
    rows = []
    times = {}
    for be in ("numpy", "numba") if backend.numba_available() else ("numpy",):
        times[be] = _best(lambda be=be: system.step(state, 1 / 60, substeps=sub, backend=be), 2 if quick else 5) / sub
    peer, peer_ms = _newton_cloth(n, sub, quick)
    label = f"XPBD cloth {n}x{n} ({len(dc.rest)} constraints), one sub-step"
    rows.append(Row(f"{label}, numpy", times["numpy"] * 1e3, "ms", peer, peer_ms, False, "numba >= 5x numpy"))
    if "numba" in times:
        rows.append(Row(f"{label}, numba", times["numba"] * 1e3, "ms", peer, peer_ms, False,
                        f"{times['numpy'] / times['numba']:.1f}x numpy"))
    return rows


def _newton_cloth(n: int, sub: int, quick: bool) -> tuple[str | None, float | None]:
    """ms per XPBD sub-step of newton's SolverXPBD on a same-size cloth grid (CPU), or (None, None)."""
    try:
        import newton  # type: ignore[import-not-found]
        import warp as wp  # type: ignore[import-not-found]
    except Exception:  # any import failure means "not available"
        return None, None
    try:
        wp.config.quiet = True
        wp.init()
        with wp.ScopedDevice("cpu"):
            builder = newton.ModelBuilder()
            builder.add_cloth_grid(pos=wp.vec3(0.0, 0.0, 1.0), rot=wp.quat_identity(), vel=wp.vec3(0.0, 0.0, 0.0),
                                   dim_x=n - 1, dim_y=n - 1, cell_x=0.01, cell_y=0.01, mass=1e-3, fix_left=True)
            model = builder.finalize()
            solver = newton.solvers.SolverXPBD(model, iterations=1)
            s0, s1 = model.state(), model.state()
            control = model.control()
            contacts = None
            dt = 1 / 60 / sub

            def run() -> None:
                nonlocal s0, s1
                for _ in range(sub):
                    s0.clear_forces()
                    solver.step(s0, s1, control, contacts, dt)
                    s0, s1 = s1, s0
                wp.synchronize()

            t = _best(run, 2 if quick else 5) / sub
        return "newton SolverXPBD (CPU)", t * 1e3
    except Exception as err:  # an API mismatch must not break the other figures
        print(f"# newton peer skipped: {type(err).__name__}: {err}")
        return None, None


def _spring_setup(n_chains: int, fps: float, seconds: float = 1.0):
    names = ["root", "anchor"] + [f"b{k}" for k in range(8)]
    offsets = [[0, 0, 0], [0, 1.5, 0]] + [[0, -0.05, 0]] * 8
    offsets[2] = [0, 0, 0]
    sk = Skeleton.from_arrays(names, [-1, 0, 1, 2, 3, 4, 5, 6, 7, 8], offsets,
                              [[0, 1.5, 0], [0, 0, 0]] + [[0, -0.05, 0]] * 8)
    springs = SpringBones(sk, [SpringChain(tuple(names[2:]), stiffness=1.0, gravity_power=1.0, drag_force=0.4,
                                           hit_radius=0.01, collider_groups=(0,))],
                          [SpringCollider("anchor", 0.08, (0.0, -0.2, 0.06))], [ColliderGroup((0,))])
    ts = np.arange(0.0, seconds + 1e-9, 1 / fps)
    rng = np.random.default_rng(0)
    phase = rng.uniform(0, 2 * np.pi, n_chains)
    freq = rng.uniform(0.5, 2.0, n_chains)
    trans = np.zeros((n_chains, ts.size, 10, 3))
    trans[..., 0, 0] = 0.2 * np.sin(freq[:, None] * 2 * np.pi * ts + phase[:, None])
    pose = np.zeros((n_chains, ts.size, 10, 3))
    pose[..., 1, 2] = 0.5 * np.sin(freq[:, None] * 3 * ts + phase[:, None])
    world = forward_kinematics(sk, pose, trans, backend="numpy").local_from_bone  # (N, F, 10, 4, 4)
    return springs, ts, np.ascontiguousarray(world)


def _spring_rows(quick: bool) -> list[Row]:
    n_chains = 100 if quick else 1000
    fps = 60.0
    springs, ts, world = _spring_setup(n_chains, fps)
    seconds = float(ts[-1])
    rows = []
    bes = ("numpy", "numba") if backend.numba_available() else ("numpy",)
    for mode in ("spec", "substep"):
        figs = {}
        for be in bes:
            t = _best(lambda be=be, mode=mode: simulate_spring_bones(springs, (ts, world), mode=mode, backend=be),
                      1 if (quick or be == "numpy") else 3)
            figs[be] = n_chains * seconds / t
        what = "spec, 60 fps" if mode == "spec" else "sub-stepped, 240 Hz"
        for be in bes:
            rows.append(Row(f"{n_chains} chains x 8 bones, 1 s, {what}, {be}", figs[be], "chains/s", None, None,
                            True, f"{figs[be] / figs['numpy']:.0f}x numpy" if be != "numpy" else ""))
    return rows


def run(quick: bool = False) -> list[Row]:
    return _cloth_rows(quick) + _spring_rows(quick)
