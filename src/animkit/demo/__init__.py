"""``animkit demo``: the end-to-end demo on the built-in humanoid.

:mod:`~animkit.demo.pipeline` runs it (:func:`run_demo`) over the scene of :mod:`~animkit.demo.scenario` (the door,
the keyed poses, camera, light and IK handle), the computing stages of :mod:`~animkit.demo.steps` (IK reach,
weight heat map, glTF export) and :mod:`~animkit.demo.secondary` (spring bones), writing through
:mod:`~animkit.demo.output`.  :mod:`~animkit.demo.model` is the ``--model FILE`` run, :mod:`~animkit.demo.mocap`
the ``--mocap FILE.bvh`` run.
"""

from .output import DemoResult, plot_curves, write_png
from .pipeline import run_demo
from .scenario import DEMO_SPLINES, DOOR, demo_keys

__all__ = ["DEMO_SPLINES", "DOOR", "DemoResult", "demo_keys", "plot_curves", "run_demo", "write_png"]
