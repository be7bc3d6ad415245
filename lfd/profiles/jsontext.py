"""Decoding JSON text into an object, with one-line errors that name the source."""

from __future__ import annotations

import json
from typing import Any

from lfd.errors import ProfileError

__all__ = ["decode_json_object"]


def decode_json_object(data: Any, *, source: str | None = None) -> dict[str, Any]:
    """A JSON object from text, bytes or an already-decoded value.

    A JSON *string* holding the object (HoloPlay Bridge's ``calibration`` field) is
    decoded a second time.

    Raises
    ------
    ProfileError
        Not UTF-8, malformed JSON (with line and column), or not an object.
    """
    if isinstance(data, bytes | bytearray):
        try:
            data = bytes(data).decode("utf-8-sig")
        except UnicodeDecodeError as error:
            raise ProfileError(
                f"not UTF-8 text ({error.reason} at byte {error.start})", source=source
            ) from None
    for _ in range(2):
        if not isinstance(data, str):
            break
        try:
            data = json.loads(data)
        except json.JSONDecodeError as error:
            raise ProfileError(
                f"malformed JSON: {error.msg} at line {error.lineno} column {error.colno}",
                source=source,
            ) from None
    if not isinstance(data, dict):
        raise ProfileError(f"expected a JSON object, got {type(data).__name__}", source=source)
    return data
