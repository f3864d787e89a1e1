"""The ``animkit`` command: a click group whose subcommands are imported only when they run.

Every subcommand lives in its own module under :mod:`animkit.cli` and is listed in ``_COMMANDS``.  Errors of
animkit's own types (and unreadable files) print one line, ``animkit: error: ...``, and exit with status 1; a
raw traceback is shown only with ``--debug``.
"""

from __future__ import annotations

import importlib
import sys
import warnings
from typing import Any

import click

from .. import __version__
from ..errors import AnimkitError

# name -> ("module", "attribute", "one-line help"); the module is imported only when the command is used.
_COMMANDS: dict[str, tuple[str, str, str]] = {
    "convert": ("animkit.cli.convert_cmd", "convert", "Convert between BVH and glTF (.bvh, .gltf, .glb)."),
    "demo": ("animkit.cli.demo_cmd", "demo", "Run the end-to-end demo on the built-in character."),
    "render": ("animkit.cli.render_cmd", "render", "Render a glTF or BVH animation to PNG, GIF or MP4."),
    "splines": ("animkit.cli.splines_cmd", "splines", "Spline property report and plots."),
    "dynamics": ("animkit.cli.dynamics_cmd", "dynamics", "Integrator report (order, energy drift, cost per step)."),
    "info": ("animkit.cli.rig_cmd", "info", "Print a file's hierarchy, channels, frame count and duration."),
    "bake": ("animkit.cli.rig_cmd", "bake", "Bake a BVH or glTF file to arrays for machine learning (.npz, .csv)."),
    "batch": ("animkit.cli.batch_cmd", "batch", "Bake folders of motion files on Dask, resumable, optionally packed."),
    "clean": ("animkit.cli.clean_cmd", "clean", "Clean motion capture: filters, spikes, gaps, foot skate."),
    "reduce": ("animkit.cli.clean_cmd", "reduce", "Reduce keyframes with a bound on joint positions in space."),
    "ik": ("animkit.cli.ik_cmd", "ik", "Solve inverse kinematics for bone-tip handles; write the pose."),
    "edit": ("animkit.cli.edit_cmd", "edit", "Open the interactive animation editor in the browser (viser)."),
    "retarget": ("animkit.cli.retarget_cmd", "retarget", "Put a motion (BVH, glTF) on another character."),
}


class _LazyGroup(click.Group):
    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(_COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in _COMMANDS:
            return None
        module, attr, _ = _COMMANDS[cmd_name]
        cmd = getattr(importlib.import_module(module), attr)
        assert isinstance(cmd, click.Command)
        return cmd

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        rows = [(name, _COMMANDS[name][2]) for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=_LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="animkit")
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors.")
@click.pass_context
def cli(ctx: click.Context, debug: bool) -> None:
    """animkit: keyframe character animation (splines, rigs, FK/IK, skinning, BVH, glTF)."""
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug


def main(argv: list[str] | None = None) -> Any:
    """Entry point of the console script; returns the exit status."""
    args = sys.argv[1:] if argv is None else argv
    debug = "--debug" in args
    if not debug:
        warnings.showwarning = _show_warning_one_line
    try:
        return cli.main(args=args, prog_name="animkit", standalone_mode=False)
    except click.exceptions.Abort:  # click's form of Ctrl-C (and of an aborted prompt)
        click.echo("\nanimkit: interrupted", err=True)
        sys.exit(130)
    except click.UsageError as err:
        # one line for every command's bad options / arguments; a bare group's own help stays as it is
        if type(err).__name__ == "NoArgsIsHelpError":
            err.show()
        else:
            where = f" (see '{err.ctx.command_path} --help')" if err.ctx is not None else ""
            click.echo(f"animkit: error: {err.format_message()}{where}", err=True)
        sys.exit(err.exit_code)
    except click.ClickException as err:
        err.show()
        sys.exit(err.exit_code)
    except click.exceptions.Exit as err:
        sys.exit(err.exit_code)
    except (AnimkitError, OSError) as err:
        if debug:
            raise
        msg = str(err) if isinstance(err, AnimkitError) else _os_error_message(err)
        click.echo(f"animkit: error: {msg}", err=True)
        sys.exit(1)
    except KeyboardInterrupt:
        click.echo("animkit: interrupted", err=True)
        sys.exit(130)


def _show_warning_one_line(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                           file: Any = None, line: str | None = None) -> None:
    """Print warnings as one ``animkit: warning: ...`` line (no source line), like the one-line errors."""
    click.echo(f"animkit: warning: {message}", err=True)


def _os_error_message(err: OSError) -> str:
    if err.filename is not None:
        return f"{err.filename}: {err.strerror or err}"
    return str(err)


if __name__ == "__main__":  # pragma: no cover
    main()
