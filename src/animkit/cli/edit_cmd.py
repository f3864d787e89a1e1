"""``animkit edit [FILE] [--port N] [--host H]``: open the interactive animation editor in the browser.

FILE is a glTF / BVH / JSON rig (:func:`animkit.load`) or a ``*.clip.json`` of keys for the built-in humanoid; without
FILE the built-in humanoid (:func:`animkit.characters.default_character`) opens.  The server binds ``127.0.0.1`` on a
free port unless ``--port`` is given (a port in use is an error, never a silent other port) and prints the URL it
really serves; any other ``--host`` must be asked for explicitly and gives a warning (the editor has no
authentication).  The browser can save only inside ``--root`` (default: the folder of ``--save``, else of FILE,
else the working folder).  Needs the ``edit`` extra (viser).  Ctrl-C stops it.
"""

from __future__ import annotations

import time
from pathlib import Path

import click

from ..errors import InvalidInputError

_LOOPBACK = ("127.0.0.1", "localhost", "::1")


def _check_host(host: str | None) -> str:
    """The host to bind: loopback by default; anything else only when given explicitly, with a warning."""
    if host is None:
        return "127.0.0.1"
    h = host.strip()
    if not h:
        raise InvalidInputError("--host must not be empty")
    if h not in _LOOPBACK:
        click.echo(f"animkit: warning: serving the editor on {h}: anyone who can reach this address can edit and "
                   "save files as you (no authentication)", err=True)
    return h


@click.command("edit")
@click.argument("file", required=False, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--port", type=click.IntRange(1, 65535), default=None, help="TCP port (default: a free one).")
@click.option("--host", default=None, help="Interface to bind (default 127.0.0.1; others print a warning).")
@click.option("--save", "save_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Where the Save button writes (.glb; the clip JSON goes beside it), inside --root.")
@click.option("--root", type=click.Path(file_okay=False, exists=True, path_type=Path), default=None,
              help="Folder the browser may save into (default: that of --save, else of FILE, else the working "
                   "folder); paths outside it, also through symlinks, are refused.")
@click.option("--allow-host", "allow_hosts", multiple=True, metavar="NAME",
              help="Also answer requests for this host name (repeatable; localhost and IP addresses need none).")
@click.option("--no-env-map", is_flag=True, help="Turn off viser's environment lighting (faster software WebGL).")
@click.option("--fps", type=float, default=None,
              help="Frames per second of the timeline (default: the file's own rate; 30 for the humanoid).")
@click.option("--frames", type=click.IntRange(1, 100000), default=None,
              help="Last frame of the timeline (default: the file's last key; 60 for the humanoid).")
@click.option("--animation", default=None, help="glTF animation to open (index or name; default the first).")
@click.option("--antialias", type=click.Choice(["auto", "on", "off"]), default="auto", show_default=True,
              help="Multisampling of the 3D view; auto: off when the browser renders WebGL in software.")
@click.option("--shading", type=click.Choice(["auto", "standard", "toon"]), default="auto", show_default=True,
              help="The mesh's material; auto: toon (about half the cost) while a tab renders WebGL in software.")
def edit(file: Path | None, port: int | None, host: str | None, save_path: Path | None, root: Path | None,
         allow_hosts: tuple[str, ...], no_env_map: bool, fps: float | None, frames: int | None,
         animation: str | None, antialias: str, shading: str) -> None:
    """Open the animation editor (keys, FK/IK posing, splines, weight paint) in the browser."""
    from ..editor import EditorState
    from ..editor.server import EditorServer

    h = _check_host(host)
    if file is not None:
        state = EditorState.from_file(file, fps=fps, end=frames, animation=animation)
    else:
        state = EditorState.from_default(fps=30.0 if fps is None else fps, end=60 if frames is None else frames)
    srv = EditorServer(state, host=h, port=port, environment_map=not no_env_map, save_path=save_path, root=root,
                       allowed_hosts=allow_hosts, antialias=antialias, shading=shading)
    click.echo(f"animkit editor: {srv.url}  (Ctrl-C to stop; saves go to {srv.root})")
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        srv.close()
