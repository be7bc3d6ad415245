"""Decoding JSON text into an object, with one-line errors that name the source.

Strict where Python's :mod:`json` is lenient: ``NaN``, ``Infinity`` and numbers that
overflow to infinity (``1e400``) are refused (RFC 8259 §6 has no such values; kept,
they would be written back as bare ``NaN``), and so are integers of more than
:data:`MAX_INTEGER_DIGITS` digits (no profile field needs them, and ``int()`` of
thousands of digits is slow or refused). Input nested too deeply for the parser is a
:class:`ProfileError`, not a ``RecursionError``.
"""

from __future__ import annotations

import json
import math
from typing import Any

from lfd.errors import ProfileError

__all__ = ["MAX_INTEGER_DIGITS", "decode_json_object", "non_finite_path"]

#: Longest integer accepted in profile JSON, digits (a 64-bit integer has at most 20).
MAX_INTEGER_DIGITS = 20


def _strict_json(text: str, source: str | None) -> Any:
    def parse_int(digits: str) -> int:
        if len(digits.lstrip("-")) > MAX_INTEGER_DIGITS:
            raise ProfileError(
                f"an integer of {len(digits.lstrip('-'))} digits is no profile value "
                f"(at most {MAX_INTEGER_DIGITS})",
                source=source,
            )
        return int(digits)

    try:
        data = json.loads(text, parse_int=parse_int)
    except RecursionError:
        raise ProfileError("the JSON is nested too deeply to read", source=source) from None
    where = non_finite_path(data)
    if where is not None:
        raise ProfileError(
            "is not a finite number (NaN, Infinity or an overflow such as 1e400; JSON has "
            "neither NaN nor infinity)",
            field=where,
            source=source,
        )
    return data


def non_finite_path(value: Any, path: str = "") -> str | None:
    """The dotted path of the first NaN or infinity inside a JSON-like value, or None.

    Walks dicts, lists and tuples without recursion (input nested thousands deep must
    not overflow the stack).
    """
    pending: list[tuple[str, Any]] = [(path, value)]
    while pending:
        where, item = pending.pop()
        if isinstance(item, float) and not math.isfinite(item):
            return where or "(top level)"
        if isinstance(item, dict):
            pending.extend((f"{where}.{key}" if where else str(key), v) for key, v in item.items())
        elif isinstance(item, list | tuple):
            pending.extend((f"{where}[{index}]", v) for index, v in enumerate(item))
    return None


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
            data = _strict_json(data, source)
        except json.JSONDecodeError as error:
            raise ProfileError(
                f"malformed JSON: {error.msg} at line {error.lineno} column {error.colno}",
                source=source,
            ) from None
    if not isinstance(data, dict):
        raise ProfileError(f"expected a JSON object, got {type(data).__name__}", source=source)
    return data
