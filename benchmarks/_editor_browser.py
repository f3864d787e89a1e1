"""The editor in headless Chromium (software WebGL, 1280x800, built-in humanoid, no environment map): time to the
first rendered frame, drag event to updated frame, displayed frames per second during playback.

The page is instrumented with an init script: viser decodes its WebSocket messages in a Web Worker and posts
them to the page in batches; the probe records when each batch arrives and whether it touches the mesh node
``/character/mesh`` (bone transforms with client skinning, the vertex array without, or the mesh itself), every
animation frame's start and every ``mousemove``.  An update is *displayed* once the animation frame after the one
that rendered it has started (the frame that drew it is finished), so:

* first frame: from navigation start to the second animation frame after the mesh arrived;
* drag: from a mouse move on the *Rot x* slider (FK posing of the left forearm) to the second animation frame
  after the first mesh update that followed it (moves 150 ms apart: viser passes on at most one slider value per
  50 ms; a move whose value was dropped is not counted);
* playback: animation frames that show a new mesh update, per second, over 4 s of playing at 30 fps.

Peers, measured in the same run: the same page with ``client_skinning=False`` (the whole vertex array per update).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from typing import Any

import numpy as np

CHROMIUM = os.environ.get("ANIMKIT_CHROMIUM", "/usr/bin/chromium")
ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-quic",
        "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync"]
VIEW = {"width": 1280, "height": 800}

_PROBE = """
(() => {
  const A = window.__akb = {msgs: [], rafs: [], moves: []};
  const OrigWorker = window.Worker;
  window.Worker = class extends OrigWorker {
    constructor(...a) {
      super(...a);
      this.addEventListener("message", (ev) => {
        const t = performance.now();
        const d = ev.data;
        if (!d || !Array.isArray(d.messages)) return;
        let mesh = 0;
        for (const m of d.messages) if (m && m.name === "/character/mesh") { mesh = 1; break; }
        A.msgs.push([t, mesh]);
      });
    }
  };
  const loop = () => { A.rafs.push(performance.now()); requestAnimationFrame(loop); };
  requestAnimationFrame(loop);
  window.addEventListener("mousemove", () => A.moves.push(performance.now()), true);
})();
"""


def available() -> str | None:
    """None when the browser benchmark can run, else why not."""
    try:
        import playwright.sync_api  # noqa: F401
        import viser  # noqa: F401
    except ImportError as err:
        return f"missing {err.name}"
    if not (os.path.exists(CHROMIUM) or shutil.which(CHROMIUM)):
        return f"no chromium at {CHROMIUM}"
    return None


def _displayed(rafs: np.ndarray, t: float) -> float | None:
    """Start of the second animation frame at or after ``t`` (the frame that drew the change is done)."""
    i = int(np.searchsorted(rafs, t))
    return float(rafs[i + 1]) if i + 1 < rafs.size else None


def _probe(pg: Any) -> dict[str, np.ndarray]:
    a = pg.evaluate("({msgs: __akb.msgs, rafs: __akb.rafs, moves: __akb.moves})")
    out = {k: np.array(v, dtype=float) for k, v in a.items()}
    out["mesh"] = np.sort(out["msgs"].reshape(-1, 2)[:, 0][out["msgs"].reshape(-1, 2)[:, 1] > 0])
    return out


def measure(client_skinning: bool) -> dict[str, float]:
    """First frame (s), median drag latency (ms) and displayed fps during playback, for one page."""
    from playwright.sync_api import sync_playwright

    from animkit.editor import EditorState
    from animkit.editor.server import EditorServer

    st = EditorState.from_default(ik_backend="numpy")
    st.select("forearm_l")
    for f, v in ((0, -0.2), (30, -1.4), (60, -0.2)):
        st.set_frame(f)
        st.set_dof(0, v)
        st.set_key("all")
    st.set_frame(0)
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as root:
        srv = EditorServer(st, environment_map=False, warm_numba=False, root=root, client_skinning=client_skinning)
        try:
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True, timeout=60_000)
                try:
                    pg = browser.new_page(viewport=VIEW)
                    pg.add_init_script(_PROBE)
                    pg.goto(srv.url, timeout=60_000)
                    pg.wait_for_function("__akb.msgs.some(m => m[1]) && window.animkit && animkit.doc",
                                         timeout=60_000)
                    time.sleep(1.0)
                    pr = _probe(pg)
                    shown = _displayed(pr["rafs"], float(pr["mesh"][0]))
                    out["first_frame_s"] = (shown if shown is not None else float(pr["rafs"][-1])) / 1000.0
                    out["drag_ms"] = _drag(pg)
                    out["fps"] = _playback(pg, srv)
                finally:
                    browser.close()
        finally:
            srv.close()
    return out


def _drag(pg: Any) -> float:
    i = pg.evaluate("""() => [...document.querySelectorAll('[role=slider]')].findIndex(s => {
        let el = s;
        for (let k = 0; k < 8 && el; k++, el = el.parentElement) {
            const lab = el.querySelector && el.querySelector('label');
            if (lab) return lab.textContent.trim() === 'Rot x';
        }
        return false; })""")
    box = pg.locator("[role=slider]").nth(int(i)).bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    n = 24
    pg.mouse.move(x, y)
    pg.mouse.down()
    for k in range(1, n + 1):
        pg.mouse.move(x - 3 * k, y)
        time.sleep(0.15)
    pg.mouse.up()
    time.sleep(0.5)
    pr = _probe(pg)
    moves, mesh = pr["moves"][-n:], pr["mesh"]
    lat = []
    for k, t in enumerate(moves):
        nxt = moves[k + 1] if k + 1 < moves.size else np.inf
        j = int(np.searchsorted(mesh, t))
        if j < mesh.size and mesh[j] < nxt:  # this move's update (viser may drop a move's value)
            shown = _displayed(pr["rafs"], float(mesh[j]))
            if shown is not None:
                lat.append(shown - t)
    return float(np.median(lat)) if lat else float("nan")


def _playback(pg: Any, srv: Any) -> float:
    with srv.lock:
        srv.set_frame(0)
        srv.state.playing = True
    time.sleep(0.5)
    t0 = float(pg.evaluate("performance.now()"))
    time.sleep(4.0)
    t1 = float(pg.evaluate("performance.now()"))
    with srv.lock:
        srv.state.playing = False
    pr = _probe(pg)
    mesh = pr["mesh"][(pr["mesh"] >= t0) & (pr["mesh"] < t1)]
    frames = {int(np.searchsorted(pr["rafs"], t)) for t in mesh}  # the animation frame that draws each update
    return len(frames) / ((t1 - t0) / 1000.0)
