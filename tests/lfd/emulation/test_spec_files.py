"""Emulation specs and fault plans from files: bad files are one clear InputError, never a hang."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from lfd.emulation import EmulatedGen1Panel, FaultPlan, FaultRule
from lfd.emulation.faults import MAX_SPEC_BYTES, FaultKind
from lfd.emulation.spec import parse_emulate_option
from lfd.errors import InputError

READERS = {
    "fault plan": FaultPlan.from_file,
    "emulated panel spec": parse_emulate_option,
    "calibration": EmulatedGen1Panel.from_file,
}


@pytest.mark.parametrize("what", READERS)
def test_a_fifo_is_refused_at_once(tmp_path: Path, what: str) -> None:
    fifo = tmp_path / "spec.json"
    os.mkfifo(fifo)  # no writer: opening it for reading would wait forever
    started = time.monotonic()
    with pytest.raises(InputError, match=f"cannot read {what}: not a regular file"):
        READERS[what](str(fifo))
    assert time.monotonic() - started < 5


@pytest.mark.parametrize("what", READERS)
def test_bytes_that_are_not_utf8_are_named(tmp_path: Path, what: str) -> None:
    path = tmp_path / "spec.json"
    path.write_bytes(b'{"spec": "1.0"\xff}')
    with pytest.raises(InputError, match=rf"{what} is not UTF-8 text \(byte 14 is 0xff\)"):
        READERS[what](str(path))


def test_a_huge_file_is_refused_before_reading_it(tmp_path: Path) -> None:
    path = tmp_path / "plan.json"
    with path.open("wb") as handle:
        handle.truncate(MAX_SPEC_BYTES + 1)
    with pytest.raises(InputError, match="over the 1048576-byte limit"):
        FaultPlan.from_file(path)


def test_a_kind_the_device_cannot_inject_is_an_input_error() -> None:
    with pytest.raises(InputError, match="emulated Gen1 panel cannot inject fault kind"):
        EmulatedGen1Panel({"serial": "x"}, FaultPlan((FaultRule(FaultKind.BUSY),)))
