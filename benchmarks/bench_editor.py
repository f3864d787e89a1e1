"""Editor benchmark: the per-update work of a drag on the default humanoid (21 bones, ~4900 vertices).

* IK drag update: :meth:`EditorState.move_handle` (warm-started DLS from the current pose, handle on the left hand)
  + LBS skinning of the whole mesh + joints/tips, per update; peer: the same target solved cold (bind-pose start,
  default restarts) + skinning, i.e. what an editor without warm starts would pay.
* Server push (Python side only, no browser attached): one vertex-array message per update (the editor's
  :meth:`EditorServer.refresh`) against one message per bone transform (position + rotation of 21 frames).
* Timeline: pose of every frame of a 61-frame range in one call against one call per frame.
* In headless Chromium (software WebGL, 1280x800, no environment map; see ``_editor_browser.py``): time to the
  first rendered frame, FK slider drag to the updated frame, displayed frames per second during playback; the
  editor skins on the client (an update sends bone transforms), the peer sends the posed vertex array per update
  (``EditorServer(client_skinning=False)``).  Skipped without Playwright / Chromium.  These figures depend on the
  machine's load (software rendering on shared cores): the row names carry the 1-minute load average.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import Row, best_time
from animkit.editor import EditorState


def _drag_state(backend: str) -> tuple[EditorState, int, np.ndarray]:
    st = EditorState.from_default(ik_backend=backend)
    st.set_dof(0, -0.7, bone="forearm_l")
    st.commit()
    b = st.select("hand_l")
    return st, b, st.add_handle()


def _drag_row(backend: str, rep: int) -> Row:
    from animkit.ik import chain_mask, solve

    st, b, t0 = _drag_state(backend)
    sk = st.skeleton
    chain = st.ik_chain(b)  # the handle's bone and its ancestors that the editor's IK moves
    active = chain_mask(sk, [sk.names[b]], chain_root=sk.names[chain[-1]])
    k = [0]

    def target() -> np.ndarray:
        return t0 + 0.03 * np.array([np.sin(0.3 * k[0]), np.cos(0.2 * k[0]) - 1, 0.0])

    def drag() -> None:
        k[0] += 1
        st.move_handle(target())
        st.skinned_vertices()
        st.joints_and_tips()

    def cold() -> None:
        solve(sk, {b: target()}, pose=sk.zero_pose(), translations=st.translations, active=active,
              backend=backend, seed=0)
        st.skinned_vertices()
        st.joints_and_tips()

    t_warm = best_time(drag, repeat=rep, number=5)
    t_cold = best_time(cold, repeat=rep, number=2)
    return Row(f"IK drag update (IK {backend} + LBS 4.9k verts)", t_warm * 1e3, "ms", "cold IK solve", t_cold * 1e3,
               target="well under 30 ms")


def _browser_rows() -> list[Row]:
    import os

    import _editor_browser as eb

    why = eb.available()
    if why is not None:
        print(f"editor browser rows skipped: {why}", file=sys.stderr)
        return []
    client = eb.measure(client_skinning=True)
    verts = eb.measure(client_skinning=False)
    load = os.getloadavg()[0]
    tag = f"(headless Chromium, load {load:.1f})"
    return [
        Row(f"browser: first rendered frame {tag}", client["first_frame_s"], "s", "vertex arrays",
            verts["first_frame_s"], target="<= 2 s"),
        Row(f"browser: FK slider drag -> updated frame {tag}", client["drag_ms"], "ms", "vertex arrays",
            verts["drag_ms"], target="<= 60 ms"),
        Row(f"browser: playback, displayed frames/s {tag}", client["fps"], "fps", "vertex arrays", verts["fps"],
            higher_is_better=True, target=">= 24 fps"),
    ]


def run(quick: bool = False) -> list[Row]:
    rows: list[Row] = []
    rep = 3 if quick else 7
    from animkit.rig import numba_available

    for backend in ["numpy"] + (["numba"] if numba_available() else []):
        rows.append(_drag_row(backend, rep))

    try:
        from animkit.editor.server import EditorServer
    except Exception:  # viser missing
        EditorServer = None  # type: ignore[assignment,misc]
    if EditorServer is not None:
        st = EditorState.from_default(ik_backend="numpy")
        srv = EditorServer(st, environment_map=False, warm_numba=False)
        try:
            frames = [srv.server.scene.add_frame(f"/bench/{n}", show_axes=False) for n in st.skeleton.names]
            fk = st.fk()
            m = np.asarray(fk.world_from_bone)
            from animkit.transforms import quat_from_matrix

            q = np.asarray(quat_from_matrix(m[:, :3, :3]))
            wxyz = np.concatenate([q[:, 3:], q[:, :3]], axis=1)

            tick = [0]

            def per_bone() -> None:
                tick[0] += 1  # a new value every call: viser skips unchanged properties
                for j, fr in enumerate(frames):
                    fr.position = tuple(m[j, :3, 3] + 1e-9 * tick[0])
                    fr.wxyz = tuple(wxyz[j])

            t_one = best_time(lambda: srv.refresh(gui=False), repeat=rep, number=5)
            t_bones = best_time(per_bone, repeat=rep, number=5)
            rows.append(Row("server push per update, one vertex array (python side)", t_one * 1e3, "ms",
                            "21 bone messages x 2", t_bones * 1e3))
        finally:
            srv.close()

    rows.extend(_browser_rows())

    st = EditorState.from_default(ik_backend="numpy")
    st.select("forearm_l")
    for f, v in [(0, -0.1), (15, -1.0), (40, -0.4), (60, -1.2)]:
        st.set_frame(f)
        st.set_dof(0, v)
        st.set_key("all")
    frames_all = np.arange(0, 61, dtype=float)
    t_batch = best_time(lambda: st.pose_at(frames_all), repeat=rep, number=3)
    t_loop = best_time(lambda: [st.pose_at(f) for f in frames_all], repeat=rep, number=1)
    rows.append(Row("timeline: pose of 61 frames, 21 keyed bones", t_batch * 1e3, "ms", "one call per frame",
                    t_loop * 1e3))
    return rows


if __name__ == "__main__":
    from _common import print_table

    print_table("editor", run(quick="--quick" in sys.argv))
