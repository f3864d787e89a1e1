"""Option parsing shared by the commands (the text of one option in, a value or an error naming the option out)."""

from __future__ import annotations

from ..errors import InvalidInputError

__all__ = ["parse_size"]


def parse_size(text: str, example: str = "640x480") -> tuple[int, int]:
    """``--size WxH`` as ``(width, height)`` pixels, each in 8..8192."""
    parts = text.lower().replace("*", "x").split("x")
    try:
        w, h = (int(p) for p in parts)
    except ValueError as err:
        raise InvalidInputError(f"--size must look like {example}, got {text!r}") from err
    if not (8 <= w <= 8192 and 8 <= h <= 8192):
        raise InvalidInputError(f"--size must be between 8x8 and 8192x8192 pixels, got {text!r}")
    return w, h
