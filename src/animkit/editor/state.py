"""The editor's document and every edit on it, as plain Python + numpy (no viser, no browser).

:class:`EditorState` holds one rig with its skin and its keyframes, in the lecture's (Scotty3D's) terms:

* the static model: a :class:`animkit.rig.Skeleton`, bind-pose vertices ``(V, 3)``, triangles ``(F, 3)``, skin
  weights (:class:`animkit.skinning.SkinWeights`) and vertex colours;
* the pose being edited: joint values ``pose (J, 3)`` (radians; pistons: length) and joint translations
  ``translations (J, 3)`` (used by free roots), always inside the joint limits;
* keys: per bone, ``{frame: (6,) values}`` = the bone's pose row then its translation row; each bone has a spline
  kind (any of :data:`animkit.splines.KINDS`) used to interpolate its keys (one :class:`animkit.animation.Channel`
  of 6 floats per bone);
* the timeline: current ``frame`` (int), ``fps``, the frame range ``[start, end]``;
* the selected bone, the IK handles (``{bone: target (3,)}`` pulling the bone's tip, rig-local space);
* undo and redo stacks: every edit is undoable; consecutive edits of the same gesture (a slider drag, an IK drag,
  one brush stroke) merge into one undo step until :meth:`EditorState.commit` or another kind of edit.

Moving the timeline (:meth:`EditorState.set_frame`) sets every keyed bone to its interpolated value; bones without
keys keep their current value (as in Scotty3D).  Saving writes the clip as JSON (:func:`animkit.animation.save_clip`)
and the rig + skin + clip as ``.glb`` (:func:`animkit.io.gltf.export_glb`); both writes are atomic (temp file,
fsync, rename).  A saved clip keys each bone through the binding (:func:`animkit.animation.bone_channels`):
``bones/<bone>/euler`` (ball / free), ``bones/<bone>/angle`` (hinge), ``bones/<bone>/length`` (piston), radians,
and for free roots ``bones/<bone>/translation`` (the translation row); opening a clip reads any bone channel the
binding resolves (quaternion rotations included).

The class is assembled from one module per concept, each building on the one before: :mod:`.document` (model,
document data, undo, selection, frame range), :mod:`.posing` (FK, geometry, IK), :mod:`.keys` (keys, properties,
timeline), :mod:`.painting` (skin weights) and :mod:`.files` (open, convert, save, preview).
"""

from __future__ import annotations

from .document import PROPERTIES, default_document
from .files import EditorPairWarning, Files, check_saved_pair
from .painting import PAINT_MODES

__all__ = ["PAINT_MODES", "PROPERTIES", "EditorPairWarning", "EditorState", "check_saved_pair", "default_document"]


class EditorState(Files):
    """One editable document: rig, skin, pose, keys, handles, timeline, undo history.

    Parameters
    ----------
    skeleton : animkit.rig.Skeleton
    positions : (V, 3) array_like, optional
        Bind-pose vertices (rig-local space).  Without a mesh the editor shows bones only and cannot paint.
    triangles : (F, 3) int array_like, optional
    weights : SkinWeights or (V, J) array, optional
        Skin weights; default: the lecture's capsule weights from the bone radii.
    colors : (V, 3) array_like, optional
        Vertex colours in [0, 1] (default light grey).
    fps : float
        Frames per second (> 0).
    start, end : int
        Frame range (``start < end``).
    name : str
        Document name (used for the clip and the glb).
    ik_backend : {"auto", "numba", "numpy"}
        Backend of :func:`animkit.ik.solve` (attribute ``ik_backend``, may be changed at any time; the first
        numba call compiles for seconds, so the server starts on numpy and switches once numba is warm).
    """

