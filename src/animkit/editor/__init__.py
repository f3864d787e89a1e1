"""The interactive animation editor: :class:`EditorState` (pure document logic, no GUI) and a viser front end.

``animkit edit [FILE]`` serves the editor in the browser (:mod:`animkit.editor.server`, needs the ``edit`` extra:
``pip install "animkit[edit]"``, imported lazily).  See ``docs/editor.md``.
"""

from .state import PAINT_MODES, PROPERTIES, EditorPairWarning, EditorState, check_saved_pair, default_document

__all__ = ["PAINT_MODES", "PROPERTIES", "EditorPairWarning", "EditorState", "check_saved_pair", "default_document"]
