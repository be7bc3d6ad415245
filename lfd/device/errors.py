"""Where codec errors become lfd errors: the edge between firmware_protocols and lfd.

``firmware_protocols`` imports nothing of ours, so its errors are plain ``ValueError``
subclasses. The device layer re-raises them as the matching :mod:`lfd.errors` type,
naming the device and keeping the raw bytes.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import firmware_protocols.errors as codec
from lfd.errors import DeviceStatusError, LfdTimeoutError, ProtocolError

__all__ = ["translate_protocol_errors"]


@contextmanager
def translate_protocol_errors(
    address: str, *, reply_timeout: float | None = None
) -> Iterator[None]:
    """Re-raise firmware_protocols errors as lfd errors that name ``address``.

    A read plan that ran out of attempts without any reply is a timeout
    (:class:`~lfd.errors.LfdTimeoutError`); a device status code is a
    :class:`~lfd.errors.DeviceStatusError`; anything else is a
    :class:`~lfd.errors.ProtocolError` with the raw bytes.
    """
    try:
        yield
    except codec.RetriesExhaustedError as error:
        if error.timeouts == error.attempts:
            raise LfdTimeoutError(
                f"{address}: the panel did not answer ({error})",
                address=address,
                timeout=reply_timeout,
            ) from error
        raise ProtocolError(f"{address}: {error}", raw=error.raw, address=address) from error
    except codec.DeviceStatusError as error:
        raise DeviceStatusError(error.code, error.name, error.description, raw=error.raw) from error
    except codec.ProtocolError as error:
        raise ProtocolError(f"{address}: {error}", raw=error.raw, address=address) from error
