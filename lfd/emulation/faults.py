"""Fault injection for the emulated firmware, declared as data.

A :class:`FaultPlan` is a seed and a list of :class:`FaultRule`; it loads from a dict or a JSON
file (the way pyvisa-sim declares simulated devices), so a kiosk test can keep its faults
beside its other fixtures::

    {
      "spec": "1.0",
      "seed": 7,
      "faults": [
        {"kind": "drop_reply", "count": 2},
        {"kind": "corrupt_byte", "position": 20, "pages": [1]},
        {"kind": "unplug", "after_bytes": 300}
      ]
    }

Occasions
---------
A rule is considered on each *occasion* of its kind:

- every kind except ``unplug``: each request the emulated device receives and decodes
  (Gen1: each page request, filtered by ``pages``; serial: each request, filtered by
  ``commands``). ``length_header`` and ``invalid_json`` only see page-0 requests;
  ``flash_error`` and ``interrupt_flash_write`` only see WRITE_PARAMETERS.
- ``unplug``: each connection (construction and every ``reconnect()``); on a connection where it
  fires, the device disconnects once ``after_bytes`` bytes have crossed the link (both
  directions), and every later call raises :class:`lfd.errors.DeviceDisconnectedError` until
  ``reconnect()``.

On each occasion the first ``skip`` are let pass; after that the rule fires with
``probability`` (drawn from a generator seeded by the plan's seed and the rule's index, so runs
repeat exactly) until it has fired ``count`` times (``None``: no limit).
"""

from __future__ import annotations

import enum
import json
import random
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Final

from lfd.errors import InputError

__all__ = [
    "GEN1_FAULT_KINDS",
    "LENGTH_HEADER_VARIANTS",
    "SERIAL_FAULT_KINDS",
    "SPEC_VERSION",
    "FaultInjector",
    "FaultKind",
    "FaultPlan",
    "FaultRule",
    "Firing",
    "read_spec_text",
]

SPEC_VERSION: Final = "1.0"
"""Fault plan schema version written by :meth:`FaultPlan.to_dict`; newer majors are refused."""


class FaultKind(enum.StrEnum):
    """What goes wrong."""

    DROP_REPLY = "drop_reply"
    """The request is carried out but its reply is lost."""
    STALL = "stall"
    """The device hangs for ``requests`` requests: no action, no reply."""
    CORRUPT_BYTE = "corrupt_byte"
    """One reply byte is XORed with ``xor_mask`` at ``position`` (random when None)."""
    WRONG_PAGE_ECHO = "wrong_page_echo"
    """Gen1: the device answers with the next page (a correct reply to another request)."""
    LENGTH_HEADER = "length_header"
    """Gen1: the page-0 reply carries a bad length header (``header`` says which)."""
    INVALID_JSON = "invalid_json"
    """Gen1: the page-0 reply's first JSON byte reads ``}``, so the text does not parse."""
    UNPLUG = "unplug"
    """The link drops after ``after_bytes`` bytes."""
    BUSY = "busy"
    """Serial: the device answers BUSY and does nothing."""
    FLASH_ERROR = "flash_error"
    """Serial: writing the inactive bank fails; it is left empty, the active bank intact."""
    INTERRUPT_FLASH_WRITE = "interrupt_flash_write"
    """Serial: power is lost half-way through writing the inactive bank (then unplugged)."""
    NOISE = "noise"
    """Serial: ``noise_bytes`` random bytes precede the reply on the line."""
    LATE_REPLY = "late_reply"
    """Gen1: the reply comes too late for its request's wait: it arrives after the host's
    next request, just before that request's own reply."""


GEN1_FAULT_KINDS: Final = frozenset(
    {
        FaultKind.DROP_REPLY,
        FaultKind.STALL,
        FaultKind.CORRUPT_BYTE,
        FaultKind.WRONG_PAGE_ECHO,
        FaultKind.LENGTH_HEADER,
        FaultKind.INVALID_JSON,
        FaultKind.UNPLUG,
        FaultKind.LATE_REPLY,
    }
)
"""Kinds the emulated Gen1 panel understands."""

SERIAL_FAULT_KINDS: Final = frozenset(
    {
        FaultKind.DROP_REPLY,
        FaultKind.STALL,
        FaultKind.CORRUPT_BYTE,
        FaultKind.UNPLUG,
        FaultKind.BUSY,
        FaultKind.FLASH_ERROR,
        FaultKind.INTERRUPT_FLASH_WRITE,
        FaultKind.NOISE,
    }
)
"""Kinds the emulated serial panel understands."""

LENGTH_HEADER_VARIANTS: Final = ("erased", "zero", "oversize", "truncated", "overlong")
"""``erased`` 0xFFFFFFFF; ``zero`` 0; ``oversize`` one over the host's 64 KiB bound;
``truncated`` half the real length (the JSON is cut); ``overlong`` the real length + 64 (the
host reads erased padding into the JSON)."""


#: Largest emulation spec or fault plan file read, bytes (real ones are under 1 KiB).
MAX_SPEC_BYTES: Final = 1 << 20


def read_spec_text(path: str | Path, what: str) -> str:
    """The text of a small JSON file naming an emulated panel or its faults.

    Raises
    ------
    lfd.errors.InputError
        Missing, unreadable, not a regular file (refused without blocking on a FIFO), over
        :data:`MAX_SPEC_BYTES`, or not UTF-8; the message names ``what`` and the file.
    """
    from lfd.files import read_regular_file

    try:
        data = read_regular_file(path, max_bytes=MAX_SPEC_BYTES)
    except InputError as error:
        raise InputError(f"cannot read {what}: {error.problem}", path=str(path)) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise InputError(
            f"{what} is not UTF-8 text (byte {error.start} is 0x{data[error.start]:02x})",
            path=str(path),
        ) from None


@dataclass(frozen=True, slots=True)
class FaultRule:
    """One declared fault.

    Attributes
    ----------
    kind
        What goes wrong (:class:`FaultKind`).
    count
        Most times it fires, >= 0; None for no limit. Default 1.
    probability
        Chance of firing on each occasion past ``skip``, 0..1. Default 1.
    skip
        Occasions let pass before the rule can fire, >= 0.
    pages
        Gen1: the pages whose requests are occasions (empty: all).
    commands
        Serial: the command names (``"WRITE_PARAMETERS"`` ...) whose requests are occasions
        (empty: all).
    position
        ``corrupt_byte``: index into the reply (negative counts from its end); None picks one at
        random.
    xor_mask
        ``corrupt_byte``: the bits flipped, 1..255.
    requests
        ``stall``: requests the device stays silent for, >= 1.
    after_bytes
        ``unplug``: bytes crossing the link before it drops, >= 0.
    header
        ``length_header``: one of :data:`LENGTH_HEADER_VARIANTS`.
    noise_bytes
        ``noise``: bytes of noise, 1..4096.
    """

    kind: FaultKind
    count: int | None = 1
    probability: float = 1.0
    skip: int = 0
    pages: tuple[int, ...] = ()
    commands: tuple[str, ...] = ()
    position: int | None = None
    xor_mask: int = 0xFF
    requests: int = 1
    after_bytes: int = 0
    header: str = "erased"
    noise_bytes: int = 8

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", FaultKind(self.kind))
        object.__setattr__(self, "pages", tuple(self.pages))
        object.__setattr__(self, "commands", tuple(self.commands))
        if self.count is not None and self.count < 0:
            raise ValueError(f"count must be >= 0 or None, got {self.count}")
        if not 0.0 <= self.probability <= 1.0:
            raise ValueError(f"probability must be in 0..1, got {self.probability}")
        if self.skip < 0:
            raise ValueError(f"skip must be >= 0, got {self.skip}")
        if not 1 <= self.xor_mask <= 0xFF:
            raise ValueError(f"xor_mask must be in 1..255, got {self.xor_mask}")
        if self.requests < 1:
            raise ValueError(f"requests must be >= 1, got {self.requests}")
        if self.after_bytes < 0:
            raise ValueError(f"after_bytes must be >= 0, got {self.after_bytes}")
        if self.header not in LENGTH_HEADER_VARIANTS:
            raise ValueError(
                f"header must be one of {', '.join(LENGTH_HEADER_VARIANTS)}, got {self.header!r}"
            )
        if not 1 <= self.noise_bytes <= 4096:
            raise ValueError(f"noise_bytes must be in 1..4096, got {self.noise_bytes}")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> FaultRule:
        """Build a rule from a mapping of its field names; unknown keys are refused.

        Raises
        ------
        ValueError
            If a key is unknown, ``kind`` is missing or unknown, or a value is out of range.
        """
        known = {item.name for item in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown fault field(s) {', '.join(unknown)}")
        if "kind" not in data:
            raise ValueError("a fault needs a 'kind'")
        try:
            return cls(**dict(data))
        except TypeError as error:
            raise ValueError(str(error)) from error

    def to_dict(self) -> dict[str, Any]:
        """The rule as a JSON-ready mapping (only fields that differ from their default)."""
        result: dict[str, Any] = {"kind": str(self.kind)}
        for item in fields(self):
            value = getattr(self, item.name)
            if item.name != "kind" and value != item.default:
                result[item.name] = list(value) if isinstance(value, tuple) else value
        return result


@dataclass(frozen=True, slots=True)
class FaultPlan:
    """The faults an emulated device injects, and the seed that makes them repeat.

    Attributes
    ----------
    faults
        The rules, considered in order; on one occasion the first that fires wins.
    seed
        Seed of every rule's random generator.
    """

    faults: tuple[FaultRule, ...] = field(default=())
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "faults", tuple(self.faults))

    @property
    def kinds(self) -> frozenset[FaultKind]:
        """The kinds of fault the plan declares."""
        return frozenset(rule.kind for rule in self.faults)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str | None = None) -> FaultPlan:
        """Build a plan from ``{"spec": "1.0", "seed": int, "faults": [rule, ...]}``.

        ``spec`` may be left out (taken as the current version); a newer major is refused.

        Raises
        ------
        lfd.errors.InputError
            If the mapping does not describe a valid plan.
        """
        if not isinstance(data, Mapping):
            raise InputError("a fault plan must be a JSON object", path=source)
        unknown = sorted(set(data) - {"spec", "seed", "faults"})
        if unknown:
            raise InputError(f"unknown fault plan key(s) {', '.join(unknown)}", path=source)
        spec = str(data.get("spec", SPEC_VERSION))
        if spec.split(".")[0] != SPEC_VERSION.split(".")[0]:
            raise InputError(
                f"fault plan spec {spec} is not supported (this lfd reads {SPEC_VERSION})",
                path=source,
            )
        seed = data.get("seed", 0)
        if not isinstance(seed, int) or isinstance(seed, bool):
            raise InputError(f"seed must be an integer, got {seed!r}", path=source)
        entries = data.get("faults", [])
        if not isinstance(entries, Sequence) or isinstance(entries, str | bytes):
            raise InputError("'faults' must be a list", path=source)
        rules = []
        for index, entry in enumerate(entries):
            if not isinstance(entry, Mapping):
                raise InputError(f"fault {index} must be an object", path=source)
            try:
                rules.append(FaultRule.from_dict(entry))
            except ValueError as error:
                raise InputError(f"fault {index}: {error}", path=source) from error
        return cls(faults=tuple(rules), seed=seed)

    @classmethod
    def from_json(cls, text: str, *, source: str | None = None) -> FaultPlan:
        """Build a plan from JSON text (see :meth:`from_dict`)."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise InputError(f"fault plan is not JSON: {error}", path=source) from error
        return cls.from_dict(data, source=source)

    @classmethod
    def from_file(cls, path: str | Path) -> FaultPlan:
        """Read a plan from a JSON file (see :meth:`from_dict`).

        Raises
        ------
        lfd.errors.InputError
            The file is missing, not a regular file (a FIFO is refused, never waited on),
            over 1 MiB, not UTF-8, or not a valid plan.
        """
        return cls.from_json(read_spec_text(path, "fault plan"), source=str(path))

    def to_dict(self) -> dict[str, Any]:
        """The plan as a JSON-ready mapping that :meth:`from_dict` reads back."""
        return {
            "spec": SPEC_VERSION,
            "seed": self.seed,
            "faults": [rule.to_dict() for rule in self.faults],
        }

    def check_kinds(self, supported: frozenset[FaultKind], device: str) -> None:
        """Refuse a plan holding kinds the device cannot inject.

        Raises
        ------
        lfd.errors.InputError
            (a ValueError) Naming the unsupported kinds.
        """
        unsupported = sorted(str(kind) for kind in self.kinds - supported)
        if unsupported:
            raise InputError(f"{device} cannot inject fault kind(s) {', '.join(unsupported)}")


@dataclass(frozen=True, slots=True)
class Firing:
    """A rule that fired on an occasion, with its generator for any random choice it needs."""

    rule: FaultRule
    rng: random.Random


class FaultInjector:
    """Runtime state of a :class:`FaultPlan`: occasions seen and firings per rule."""

    __slots__ = ("_applied", "_plan", "_rngs", "_seen", "fired")

    def __init__(self, plan: FaultPlan) -> None:
        self._plan = plan
        # A string seed is hashed deterministically (not with the per-process hash salt).
        self._rngs = [random.Random(f"{plan.seed}:{index}") for index in range(len(plan.faults))]
        self._seen = [0] * len(plan.faults)
        self._applied = [0] * len(plan.faults)
        self.fired: dict[str, int] = {}
        """Firings per kind so far (diagnostics, tests)."""

    def fires(
        self, kind: FaultKind, *, page: int | None = None, command: str | None = None
    ) -> Firing | None:
        """Consider one occasion of ``kind``; return the firing rule, if any.

        Parameters
        ----------
        kind
            The kind of occasion.
        page
            Gen1: the requested page, matched against each rule's ``pages``.
        command
            Serial: the request's command name, matched against each rule's ``commands``.
        """
        for index, rule in enumerate(self._plan.faults):
            if rule.kind is not kind:
                continue
            if rule.pages and (page is None or page not in rule.pages):
                continue
            if rule.commands and (command is None or command not in rule.commands):
                continue
            self._seen[index] += 1
            if self._seen[index] <= rule.skip:
                continue
            if rule.count is not None and self._applied[index] >= rule.count:
                continue
            rng = self._rngs[index]
            if rule.probability < 1.0 and rng.random() >= rule.probability:
                continue
            self._applied[index] += 1
            self.fired[str(kind)] = self.fired.get(str(kind), 0) + 1
            return Firing(rule, rng)
        return None
