"""moderngl backend: OpenGL 3.3 core through a headless EGL context (no window, no X server).

``moderngl.create_standalone_context()`` asks for X11 (GLX) by default and fails on a headless machine, so the
context is made with ``backend="egl"``; on a machine without a GPU Mesa's llvmpipe renders in software
(measured ~11 ms per 640 x 480 frame for a 5k-triangle skinned mesh). One context is made per process, on first
use, and reused. Meshes are drawn with per-fragment two-sided Lambert (the shading model of
:mod:`animkit.render._job`); lines are widened to screen-space quads by a geometry shader after clipping at
the near plane; frames are read back (bottom-up in OpenGL, flipped here) one by one.
"""

from __future__ import annotations

import atexit
import os
from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import MissingDependencyError
from ._job import Prepared

NAME = "moderngl"

_state: dict[str, Any] = {}

_MESH_VS = """
#version 330
uniform mat4 clip_from_world;
in vec3 in_pos;
in vec3 in_normal;
in vec3 in_color;
out vec3 v_normal;
out vec3 v_color;
void main() {
    gl_Position = clip_from_world * vec4(in_pos, 1.0);
    v_normal = in_normal;
    v_color = in_color;
}
"""

_MESH_FS = """
#version 330
uniform vec3 light_dir;
uniform float intensity;
uniform float ambient;
in vec3 v_normal;
in vec3 v_color;
out vec4 f_color;
void main() {
    float len = length(v_normal);
    float lam = len > 1e-20 ? abs(dot(v_normal / len, light_dir)) : 0.0;
    float shade = ambient + (1.0 - ambient) * intensity * lam;
    f_color = vec4(clamp(v_color * shade, 0.0, 1.0), 1.0);
}
"""

_LINE_VS = """
#version 330
uniform mat4 clip_from_world;
in vec3 in_pos;
in vec3 in_color;
out vec3 g_color;
void main() {
    gl_Position = clip_from_world * vec4(in_pos, 1.0);
    g_color = in_color;
}
"""

# widen each segment to a quad `width` pixels across (square caps), after clipping it at the near plane
_LINE_GS = """
#version 330
layout(lines) in;
layout(triangle_strip, max_vertices = 4) out;
uniform vec2 viewport;
uniform float width;
in vec3 g_color[];
out vec3 f_col;
void emit(vec4 p, vec2 off_px) {
    gl_Position = vec4(p.xy + off_px * 2.0 / viewport * p.w, p.z, p.w);
    f_col = g_color[0];
    EmitVertex();
}
void main() {
    vec4 p0 = gl_in[0].gl_Position;
    vec4 p1 = gl_in[1].gl_Position;
    float d0 = p0.z + p0.w;
    float d1 = p1.z + p1.w;
    if (d0 < 0.0 && d1 < 0.0) return;
    if (d0 < 0.0) p0 = mix(p0, p1, d0 / (d0 - d1));
    else if (d1 < 0.0) p1 = mix(p1, p0, d1 / (d1 - d0));
    vec2 s0 = p0.xy / p0.w * viewport * 0.5;
    vec2 s1 = p1.xy / p1.w * viewport * 0.5;
    vec2 dir = s1 - s0;
    float len = length(dir);
    dir = len > 1e-6 ? dir / len : vec2(1.0, 0.0);
    vec2 nrm = vec2(-dir.y, dir.x) * (0.5 * width);
    vec2 ext = dir * (0.5 * width);
    emit(p0, -ext + nrm);
    emit(p0, -ext - nrm);
    emit(p1, ext + nrm);
    emit(p1, ext - nrm);
    EndPrimitive();
}
"""

_LINE_FS = """
#version 330
in vec3 f_col;
out vec4 f_color;
void main() { f_color = vec4(f_col, 1.0); }
"""


def _release_at_exit() -> None:
    """Release the programs and the context before the interpreter tears down (Mesa/EGL may already be unloaded
    when a context is destroyed during finalization); later ``finally`` blocks then skip their releases."""
    st = dict(_state)
    _state.clear()
    _state["error"] = "the moderngl context was released at interpreter exit"
    if st.get("pid") != os.getpid() or "ctx" not in st:
        return  # never touch a context inherited from a parent process
    for key in ("line_prog", "mesh_prog", "ctx"):
        try:
            st[key].release()
        except Exception:  # pragma: no cover - best effort at exit
            pass


def _alive(ctx: Any) -> bool:
    """Is ``ctx`` still this process's live context (not released at exit, not inherited through fork)?"""
    return _state.get("ctx") is ctx and _state.get("pid") == os.getpid()


def _context() -> Any:
    """The process's moderngl context and programs, made on first use; raises MissingDependencyError.

    One standalone EGL context per process, released by an ``atexit`` hook.  A process forked after its parent
    made a context cannot use EGL at all (Mesa's display and llvmpipe threads do not survive ``fork``: a new
    context there deadlocks on the first read-back, measured), so in such a child this raises and ``"auto"``
    falls back to the numpy rasterizer; the inherited context is never used or released.
    """
    if _state.get("pid", os.getpid()) != os.getpid():  # inherited through fork: not ours, do not touch it
        _state.clear()
        _state["error"] = ("this process was forked after its parent made an EGL context, and Mesa's EGL does not "
                           "survive fork (a new context deadlocks); render in the parent, use the 'spawn' "
                           "multiprocessing start method, or backend='numpy'")
    if "ctx" in _state:
        return _state
    if "error" in _state:
        raise MissingDependencyError(_state["error"])
    try:
        import moderngl
    except ImportError as err:
        _state["error"] = f"moderngl is not installed ({err}); install it with: pip install 'animkit[viz]'"
        raise MissingDependencyError(_state["error"]) from err
    try:
        ctx = moderngl.create_standalone_context(backend="egl", require=330)  # type: ignore[arg-type]
    except Exception as err:  # moderngl raises plain Exception when EGL or the driver is missing
        _state["error"] = (f"no headless OpenGL 3.3 context through EGL ({type(err).__name__}: {err}); on Debian/"
                           "Ubuntu install libegl1 and libgl1-mesa-dri")
        raise MissingDependencyError(_state["error"]) from err
    _state["ctx"] = ctx
    _state["pid"] = os.getpid()
    if not _state.get("atexit"):
        atexit.register(_release_at_exit)
        _state["atexit"] = True
    _state["mesh_prog"] = ctx.program(vertex_shader=_MESH_VS, fragment_shader=_MESH_FS)
    _state["line_prog"] = ctx.program(vertex_shader=_LINE_VS, geometry_shader=_LINE_GS, fragment_shader=_LINE_FS)
    _state["renderer"] = str(ctx.info.get("GL_RENDERER", "OpenGL"))
    return _state


def unavailable_reason() -> str | None:
    """None when a context can be made here, else why not."""
    try:
        _context()
    except MissingDependencyError as err:
        return str(err)
    return None


def renderer_name() -> str:
    return str(_context()["renderer"])


def _matrix_bytes(m: NDArray[np.float64]) -> bytes:
    return np.ascontiguousarray(m.T, dtype="f4").tobytes()  # GLSL mat4 uniforms are column-major


def render_chunks(prep: Prepared) -> Iterator[NDArray[np.uint8]]:
    """Yield uint8 frames (n, H, W, 3), chunk by chunk."""
    st = _context()
    ctx = st["ctx"]
    mesh_prog, line_prog = st["mesh_prog"], st["line_prog"]
    width, height = prep.size
    resources: list[Any] = []

    def keep(obj: Any) -> Any:
        resources.append(obj)
        return obj

    samples = min(4, int(ctx.max_samples)) if prep.antialias else 0
    color_rb = keep(ctx.renderbuffer((width, height), components=4, samples=samples))
    depth_rb = keep(ctx.depth_renderbuffer((width, height), samples=samples))
    fbo = keep(ctx.framebuffer(color_attachments=[color_rb], depth_attachment=depth_rb))
    if samples:
        resolve_rb = keep(ctx.renderbuffer((width, height), components=4))
        read_fbo = keep(ctx.framebuffer(color_attachments=[resolve_rb]))
    else:
        read_fbo = fbo
    try:
        mesh_draws = []
        for mesh in prep.meshes:
            v = mesh.positions.shape[1]
            bufs = [keep(ctx.buffer(reserve=v * 12)) for _ in range(3)]
            ibo = keep(ctx.buffer(np.ascontiguousarray(mesh.triangles, dtype="u4").tobytes()))
            vao = keep(ctx.vertex_array(mesh_prog, [(bufs[0], "3f", "in_pos"), (bufs[1], "3f", "in_normal"),
                                                    (bufs[2], "3f", "in_color")], index_buffer=ibo,
                                        index_element_size=4))
            mesh_draws.append((mesh, bufs, vao))
        line_draws = []
        for ln in prep.lines:
            s = ln.segments.shape[1]
            bufs = [keep(ctx.buffer(reserve=s * 24)) for _ in range(2)]
            vao = keep(ctx.vertex_array(line_prog, [(bufs[0], "3f", "in_pos"), (bufs[1], "3f", "in_color")]))
            line_draws.append((ln, bufs, vao))
        line_prog["viewport"].value = (float(width), float(height))
        bg = tuple(float(c) for c in prep.background)
        import moderngl

        step = 32
        for f0 in range(0, prep.n_frames, step):
            f1 = min(prep.n_frames, f0 + step)
            mesh_data = [(m.chunk(f0, f1), bufs, vao) for m, bufs, vao in mesh_draws]
            line_data = [(ln, ln.chunk(f0, f1), bufs, vao) for ln, bufs, vao in line_draws]
            out = np.empty((f1 - f0, height, width, 3), np.uint8)
            for i in range(f1 - f0):
                f = f0 + i
                fbo.use()
                ctx.viewport = (0, 0, width, height)
                ctx.clear(*bg, 1.0, depth=1.0)
                ctx.enable(moderngl.DEPTH_TEST)
                ctx.disable(moderngl.CULL_FACE)
                mvp = _matrix_bytes(prep.clip_from_world[f])
                if mesh_data:
                    mesh_prog["clip_from_world"].write(mvp)
                    mesh_prog["light_dir"].value = tuple(float(c) for c in prep.light_dir[f])
                    mesh_prog["intensity"].value = float(prep.light_intensity[f])
                    mesh_prog["ambient"].value = float(prep.ambient)
                for (pos, nrm, col), bufs, vao in mesh_data:
                    for buf, arr in zip(bufs, (pos[i], nrm[i], col[i])):
                        buf.write(np.ascontiguousarray(arr, dtype="f4").tobytes())
                    vao.render(moderngl.TRIANGLES)
                if line_data:
                    line_prog["clip_from_world"].write(mvp)
                # depth-tested lines first, then the on-top ones without the depth test
                for on_top in (False, True):
                    for ln, (seg, col), bufs, vao in line_data:
                        if ln.on_top != on_top:
                            continue
                        if on_top:
                            ctx.disable(moderngl.DEPTH_TEST)
                        line_prog["width"].value = float(ln.width)
                        bufs[0].write(np.ascontiguousarray(seg[i], dtype="f4").tobytes())
                        bufs[1].write(np.ascontiguousarray(np.repeat(col[i], 2, axis=0), dtype="f4").tobytes())
                        vao.render(moderngl.LINES)
                if samples:
                    ctx.copy_framebuffer(read_fbo, fbo)
                raw = read_fbo.read(components=3, alignment=1)
                out[i] = np.frombuffer(raw, np.uint8).reshape(height, width, 3)[::-1]
            yield out
    finally:
        if _alive(ctx):  # (a generator closed after the exit hook, or in a forked child, must not touch GL)
            for obj in reversed(resources):
                obj.release()

