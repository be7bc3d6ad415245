"""Lenticular serial protocol v1: checksums, stuffing, frames, payloads, and robust decoders."""

from __future__ import annotations

import contextlib
import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_protocols.errors import (
    ChecksumError,
    DeviceStatusError,
    EchoError,
    FrameError,
    FrameLengthError,
    PayloadError,
    ProtocolError,
    UnknownCommandError,
    UnsupportedVersionError,
)
from firmware_protocols.lenticular_serial import (
    MAX_ENCODED_BODY,
    MAX_PAYLOAD,
    PARAMETERS_FIXED_SIZE,
    STATUS_DESCRIPTIONS,
    BankSelector,
    Command,
    CommitRequest,
    CommitResult,
    DeviceIdentity,
    DeviceState,
    Frame,
    FrameDecoder,
    IdentifyRequest,
    LensParameters,
    ReadParametersRequest,
    Status,
    StatusRequest,
    SubpixelCell,
    WriteParametersRequest,
    WriteResult,
    cobs_decode,
    cobs_encode,
    crc16_ccitt_false,
    crc32,
    decode_commit_reply,
    decode_frame_body,
    decode_identify_reply,
    decode_parameters,
    decode_read_parameters_reply,
    decode_request,
    decode_status_reply,
    decode_write_parameters_reply,
    encode_commit_reply,
    encode_commit_request,
    encode_error_reply,
    encode_frame,
    encode_identify_reply,
    encode_identify_request,
    encode_parameters,
    encode_read_parameters_reply,
    encode_read_parameters_request,
    encode_status_reply,
    encode_status_request,
    encode_write_parameters_reply,
    encode_write_parameters_request,
    status_error,
    status_for_error,
)

# The 16" Gen3 landscape unit LKG-J00133 (looking-glass-notes §1.4 #7), as lens parameters.
J00133 = LensParameters(
    pitch=44.74761962890625,
    slope=-6.855094909667969,
    center=-0.26516956090927126,
    dpi=283.0,
    screen_width=3840,
    screen_height=2160,
    view_cone=50.0,
    inv_view=False,
    cell_pattern_mode=2,
    subpixel_cells=(
        SubpixelCell(-0.3100000023841858, 0.25, 0.2800000011920929, 0.25, 0.0, -0.25),
        SubpixelCell(-0.3100000023841858, -0.25, 0.2800000011920929, -0.25, 0.0, 0.25),
    ),
)
PORTRAIT = LensParameters(
    pitch=52.58,
    slope=-7.2,
    center=0.5,
    dpi=324.0,
    screen_width=1536,
    screen_height=2048,
    view_cone=40.0,
    flip_subpixels=True,
)
IDENTITY = DeviceIdentity(
    vendor="Acme Lenticular",
    model="AL-15 ✓",
    serial="AL15-000042",
    firmware_version=(2, 7, 11),
)


def one_frame(wire: bytes) -> Frame:
    (item,) = FrameDecoder().feed(wire)
    assert isinstance(item, Frame), item
    return item


# ---------------------------------------------------------------------------------- checksums


def test_crc_check_values() -> None:
    assert crc16_ccitt_false(b"123456789") == 0x29B1
    assert crc16_ccitt_false(b"") == 0xFFFF
    assert crc32(b"123456789") == 0xCBF43926


# Vectors from the COBS paper / the Wikipedia article's examples.
@pytest.mark.parametrize(
    ("decoded", "encoded"),
    [
        ("", "01"),
        ("00", "0101"),
        ("0000", "010101"),
        ("001100", "01021101"),
        ("11220033", "0311220233"),
        ("11223344", "0511223344"),
        ("11000000", "0211010101"),
        (bytes(range(1, 255)).hex(), "ff" + bytes(range(1, 255)).hex()),
        (bytes(range(0, 255)).hex(), "01ff" + bytes(range(1, 255)).hex()),
        (bytes(range(1, 256)).hex(), "ff" + bytes(range(1, 255)).hex() + "02ff"),
    ],
)
def test_cobs_vectors(decoded: str, encoded: str) -> None:
    assert cobs_encode(bytes.fromhex(decoded)).hex() == encoded
    assert cobs_decode(bytes.fromhex(encoded)).hex() == decoded


@pytest.mark.parametrize("encoded", ["", "00", "0311", "05112233", "021100"])
def test_cobs_rejects(encoded: str) -> None:
    with pytest.raises(FrameError):
        cobs_decode(bytes.fromhex(encoded))


@given(st.binary(max_size=2000))
def test_cobs_round_trip(data: bytes) -> None:
    encoded = cobs_encode(data)
    assert 0 not in encoded
    assert len(encoded) <= len(data) + len(data) // 254 + 1
    assert cobs_decode(encoded) == data


@given(st.binary(max_size=600))
def test_cobs_decode_gives_bytes_or_a_frame_error(data: bytes) -> None:
    with contextlib.suppress(FrameError):
        cobs_decode(data)


# ---------------------------------------------------------------------------------- frames


@pytest.mark.parametrize(
    ("wire", "frame"),
    [
        ("0005a501010701034cf500", Frame(Command.IDENTIFY, 7)),
        ("0006a5010221010401ae2a00", Frame(Command.READ_PARAMETERS, 0x21, b"\x01")),
        ("0006a50104010407efbeadde955000", Frame(Command.COMMIT, 1, bytes.fromhex("efbeadde"))),
        ("0006a5018409010406910700", Frame(0x84, 9, b"\x06")),
    ],
)
def test_frame_wire_bytes(wire: str, frame: Frame) -> None:
    assert encode_frame(frame).hex() == wire
    assert one_frame(bytes.fromhex(wire)) == frame


def test_frame_body_layout() -> None:
    body = cobs_decode(encode_frame(Frame(0x03, 0xFE, b"\x00\x01\x02"))[1:-1])
    magic, version, command, sequence, length = struct.unpack_from("<BBBBH", body)
    assert (magic, version, command, sequence, length) == (0xA5, 1, 3, 0xFE, 3)
    assert body[6:9] == b"\x00\x01\x02"
    assert struct.unpack("<H", body[9:])[0] == crc16_ccitt_false(body[:9])


def test_encode_frame_bounds() -> None:
    encode_frame(Frame(1, 0, bytes(MAX_PAYLOAD)))
    with pytest.raises(ValueError, match="over"):
        encode_frame(Frame(1, 0, bytes(MAX_PAYLOAD + 1)))
    with pytest.raises(ValueError, match="sequence"):
        encode_frame(Frame(1, 256))
    with pytest.raises(ValueError, match="command"):
        encode_frame(Frame(-1, 0))


def body_of(frame: Frame) -> bytearray:
    return bytearray(cobs_decode(encode_frame(frame)[1:-1]))


def test_decode_frame_body_errors() -> None:
    good = body_of(Frame(Command.STATUS, 5, b"abc"))
    bad_crc = bytearray(good)
    bad_crc[7] ^= 0x01
    with pytest.raises(ChecksumError) as caught:
        decode_frame_body(bytes(bad_crc))
    assert caught.value.sequence == 5
    assert caught.value.actual != caught.value.expected

    def resealed(body: bytearray) -> bytes:
        body[-2:] = struct.pack("<H", crc16_ccitt_false(bytes(body[:-2])))
        return bytes(body)

    bad_magic = bytearray(good)
    bad_magic[0] = 0x5A
    with pytest.raises(FrameError, match="starts with 0x5a"):
        decode_frame_body(resealed(bad_magic))
    bad_length = bytearray(good)
    bad_length[4] = 4
    with pytest.raises(FrameLengthError, match="says 4") as length_error:
        decode_frame_body(resealed(bad_length))
    assert (length_error.value.declared, length_error.value.actual) == (4, 3)
    with pytest.raises(FrameLengthError, match="shorter"):
        decode_frame_body(b"\xa5\x01\x01")
    with pytest.raises(FrameLengthError, match="over"):
        decode_frame_body(bytes(2000))


# ---------------------------------------------------------------------------------- decoder


def test_decoder_byte_by_byte_and_idle_delimiters() -> None:
    frames = [Frame(Command.IDENTIFY, n, bytes([n]) * n) for n in range(5)]
    wire = b"\x00\x00" + b"".join(encode_frame(frame) for frame in frames) + b"\x00"
    decoder = FrameDecoder()
    got = []
    for byte in wire:
        got += decoder.feed(bytes([byte]))
    assert got == frames
    assert decoder.buffered == 0


def test_decoder_resynchronises_after_garbage_and_a_damaged_frame() -> None:
    damaged = bytearray(encode_frame(Frame(Command.STATUS, 1)))
    damaged[3] ^= 0x40
    good = Frame(Command.STATUS, 2)
    wire = b"debug: boot\r\n" + bytes(damaged) + encode_frame(good)
    got = FrameDecoder().feed(wire)
    assert isinstance(got[0], FrameError)  # the debug text
    assert isinstance(got[1], FrameError)  # the damaged frame
    assert got[2:] == [good]


def test_decoder_bounds_a_run_without_delimiters() -> None:
    decoder = FrameDecoder()
    got = decoder.feed(b"\x01" * (MAX_ENCODED_BODY + 1))
    assert len(got) == 1
    assert isinstance(got[0], FrameLengthError)
    assert decoder.buffered == 0
    assert decoder.feed(b"\x01" * 5000) == []  # still skipping, nothing buffered
    assert decoder.buffered == 0
    frame = Frame(Command.IDENTIFY, 3)
    assert decoder.feed(encode_frame(frame)) == [frame]


def test_decoder_accepts_the_largest_frame() -> None:
    frame = Frame(Command.WRITE_PARAMETERS, 1, b"\xff" * MAX_PAYLOAD)
    wire = encode_frame(frame)
    assert len(wire) - 2 == MAX_ENCODED_BODY
    assert FrameDecoder().feed(wire) == [frame]


def test_decoder_reset_drops_a_partial_frame() -> None:
    decoder = FrameDecoder()
    wire = encode_frame(Frame(Command.IDENTIFY, 1))
    decoder.feed(wire[:-3])
    decoder.reset()
    assert decoder.feed(wire[-3:]) != [Frame(Command.IDENTIFY, 1)]


def chunked(data: bytes, cuts: list[int]) -> list[bytes]:
    points = sorted({cut % (len(data) + 1) for cut in cuts})
    pieces, last = [], 0
    for point in points:
        pieces.append(data[last:point])
        last = point
    pieces.append(data[last:])
    return pieces


def describe(items: list[Frame | FrameError]) -> list[object]:
    return [item if isinstance(item, Frame) else (type(item), str(item)) for item in items]


@settings(max_examples=300)
@given(data=st.binary(max_size=3000), cuts=st.lists(st.integers(0, 4000), max_size=12))
def test_decoder_any_bytes_any_chunking(data: bytes, cuts: list[int]) -> None:
    whole = FrameDecoder().feed(data)
    assert all(isinstance(item, Frame | FrameError) for item in whole)
    decoder = FrameDecoder()
    pieces: list[Frame | FrameError] = []
    for piece in chunked(data, cuts):
        pieces += decoder.feed(piece)
    assert describe(pieces) == describe(whole)
    assert decoder.buffered <= MAX_ENCODED_BODY


frames_strategy = st.builds(
    Frame,
    command=st.integers(0, 255),
    sequence=st.integers(0, 255),
    payload=st.binary(max_size=300),
    version=st.integers(0, 255),
)


@given(
    frames=st.lists(frames_strategy, min_size=1, max_size=5),
    noise=st.lists(st.binary(max_size=40), min_size=6, max_size=6),
    cuts=st.lists(st.integers(0, 3000), max_size=8),
)
def test_decoder_finds_every_frame_between_noise(
    frames: list[Frame], noise: list[bytes], cuts: list[int]
) -> None:
    wire = b"".join(noise[i] + encode_frame(frame) for i, frame in enumerate(frames)) + noise[-1]
    decoder = FrameDecoder()
    got: list[Frame | FrameError] = []
    for piece in chunked(wire, cuts):
        got += decoder.feed(piece)
    assert [item for item in got if isinstance(item, Frame)][-len(frames) :] == frames


# ---------------------------------------------------------------------------------- parameters


def test_parameter_block_layout() -> None:
    block = encode_parameters(J00133)
    assert len(block) == PARAMETERS_FIXED_SIZE + 2 * 48 == 164
    assert struct.unpack_from("<7d", block) == (
        44.74761962890625,
        -6.855094909667969,
        -0.26516956090927126,
        0.0,
        283.0,
        50.0,
        0.0,
    )
    assert struct.unpack_from("<2I4B", block, 56) == (3840, 2160, 0x00, 2, 2, 0)
    assert struct.unpack_from("<6d", block, 68)[0] == -0.3100000023841858
    assert encode_parameters(PORTRAIT)[64] == 0x01 | 0x08  # inv_view, flip_subpixels


@pytest.mark.parametrize("parameters", [J00133, PORTRAIT])
def test_parameter_round_trip(parameters: LensParameters) -> None:
    assert decode_parameters(encode_parameters(parameters)) == parameters


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        ({"pitch": 0.0}, "pitch"),
        ({"slope": 0.0}, "slope"),
        ({"center": math.nan}, "center"),
        ({"dpi": -1.0}, "dpi"),
        ({"view_cone": 180.0}, "view_cone"),
        ({"screen_width": 0}, "screen_width"),
        ({"screen_height": 2**32}, "screen_height"),
        ({"cell_pattern_mode": 5}, "cell_pattern_mode"),
        ({"subpixel_cells": (SubpixelCell(0, 0, 0, 0, 0, 0),) * 11}, "cells"),
        ({"subpixel_cells": (SubpixelCell(math.inf, 0, 0, 0, 0, 0),)}, "non-finite"),
    ],
)
def test_parameters_out_of_range(change: dict[str, object], problem: str) -> None:
    values = {**{name: getattr(PORTRAIT, name) for name in PORTRAIT.__slots__}, **change}
    parameters = LensParameters(**values)  # type: ignore[arg-type]
    assert any(problem in line for line in parameters.problems())
    with pytest.raises(ValueError, match=problem):
        encode_parameters(parameters)


def test_decode_parameters_rejects_bad_blocks() -> None:
    block = bytearray(encode_parameters(PORTRAIT))
    with pytest.raises(PayloadError, match="shorter"):
        decode_parameters(bytes(block[:20]))
    with pytest.raises(PayloadError, match="need"):
        decode_parameters(bytes(block) + b"\x00")
    flags = bytearray(block)
    flags[64] |= 0x80
    with pytest.raises(PayloadError, match="reserved flag"):
        decode_parameters(bytes(flags))
    reserved = bytearray(block)
    reserved[67] = 1
    with pytest.raises(PayloadError, match="reserved byte"):
        decode_parameters(bytes(reserved))
    cells = bytearray(block)
    cells[66] = 11
    with pytest.raises(PayloadError, match="at most 10"):
        decode_parameters(bytes(cells))
    nan = bytearray(block)
    nan[0:8] = struct.pack("<d", math.nan)
    with pytest.raises(PayloadError, match="pitch"):
        decode_parameters(bytes(nan))


finite = st.floats(allow_nan=False, allow_infinity=False)
parameters_strategy = st.builds(
    LensParameters,
    pitch=st.floats(min_value=1e-300, max_value=1e300),
    slope=finite.filter(lambda value: value != 0),
    center=finite,
    dpi=st.floats(min_value=1e-300, max_value=1e300),
    screen_width=st.integers(1, 2**32 - 1),
    screen_height=st.integers(1, 2**32 - 1),
    view_cone=st.floats(min_value=1e-9, max_value=179.999),
    inv_view=st.booleans(),
    flip_x=st.booleans(),
    flip_y=st.booleans(),
    flip_subpixels=st.booleans(),
    cell_pattern_mode=st.integers(0, 4),
    fringe=finite,
    vertical_angle=finite,
    subpixel_cells=st.lists(
        st.builds(SubpixelCell, finite, finite, finite, finite, finite, finite), max_size=10
    ).map(tuple),
)


@given(parameters_strategy)
def test_parameter_round_trip_keeps_every_bit(parameters: LensParameters) -> None:
    decoded = decode_parameters(encode_parameters(parameters))
    assert decoded == parameters
    assert struct.pack("<d", decoded.center) == struct.pack("<d", parameters.center)


@given(st.binary(max_size=700))
def test_decode_parameters_gives_a_value_or_a_protocol_error(block: bytes) -> None:
    try:
        parameters = decode_parameters(block)
    except ProtocolError:
        return
    assert parameters.problems() == []


# ---------------------------------------------------------------------------------- requests


@pytest.mark.parametrize(
    ("wire", "request_"),
    [
        (encode_identify_request(1), IdentifyRequest(1)),
        (encode_status_request(2), StatusRequest(2)),
        (encode_read_parameters_request(3), ReadParametersRequest(3, BankSelector.ACTIVE)),
        (
            encode_read_parameters_request(4, BankSelector.INACTIVE),
            ReadParametersRequest(4, BankSelector.INACTIVE),
        ),
        (encode_commit_request(5, 0x01020304), CommitRequest(5, 0x01020304)),
        (
            encode_write_parameters_request(6, J00133),
            WriteParametersRequest(6, encode_parameters(J00133), J00133),
        ),
    ],
)
def test_request_round_trip(wire: bytes, request_: object) -> None:
    assert decode_request(one_frame(wire)) == request_


@pytest.mark.parametrize(
    ("frame", "error", "status"),
    [
        (Frame(Command.IDENTIFY, 1, version=2), UnsupportedVersionError, Status.BAD_VERSION),
        (Frame(0x42, 1), UnknownCommandError, Status.UNKNOWN_COMMAND),
        (Frame(Command.ERROR, 1), UnknownCommandError, Status.UNKNOWN_COMMAND),
        (Frame(Command.IDENTIFY | 0x80, 1, b"\x00"), UnknownCommandError, Status.UNKNOWN_COMMAND),
        (Frame(Command.IDENTIFY, 1, b"\x00"), PayloadError, Status.BAD_PAYLOAD),
        (Frame(Command.READ_PARAMETERS, 1, b"\x02"), PayloadError, Status.BAD_PAYLOAD),
        (Frame(Command.COMMIT, 1, b"\x00\x00"), PayloadError, Status.BAD_PAYLOAD),
        (Frame(Command.WRITE_PARAMETERS, 1, bytes(68)), PayloadError, Status.BAD_PAYLOAD),
    ],
)
def test_request_rejections_and_their_status(
    frame: Frame, error: type[ProtocolError], status: Status
) -> None:
    with pytest.raises(error) as caught:
        decode_request(frame)
    assert status_for_error(caught.value) is status


def test_status_for_framing_errors() -> None:
    assert status_for_error(ChecksumError(expected=1, actual=2)) is Status.BAD_CRC
    assert status_for_error(FrameLengthError("x", declared=1, actual=2)) is Status.BAD_LENGTH
    assert status_for_error(FrameError("x")) is Status.BAD_FRAME


def test_request_encoders_refuse_bad_arguments() -> None:
    with pytest.raises(ValueError):
        encode_commit_request(1, 2**32)
    with pytest.raises(ValueError):
        encode_read_parameters_request(1, 2)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        encode_write_parameters_request(1, LensParameters(0, 1, 0, 1, 1, 1, 40))


@given(frames_strategy)
def test_decode_request_gives_a_request_or_a_protocol_error(frame: Frame) -> None:
    try:
        decode_request(frame)
    except ProtocolError as error:
        assert status_for_error(error) is not Status.OK


# ---------------------------------------------------------------------------------- replies


def test_identify_reply_round_trip_and_layout() -> None:
    frame = one_frame(encode_identify_reply(8, IDENTITY))
    assert frame.command == 0x81
    assert frame.payload[:7] == bytes([0, 1]) + struct.pack("<H", MAX_PAYLOAD) + bytes([2, 7, 11])
    assert frame.payload[7] == len("Acme Lenticular")
    assert decode_identify_reply(frame, sequence=8) == IDENTITY


def test_read_parameters_reply_round_trip() -> None:
    block = encode_parameters(J00133)
    readback = decode_read_parameters_reply(
        one_frame(encode_read_parameters_reply(3, 1, block)), sequence=3
    )
    assert (readback.bank, readback.block, readback.parameters) == (1, block, J00133)


def test_write_commit_status_replies_round_trip() -> None:
    assert decode_write_parameters_reply(
        one_frame(encode_write_parameters_reply(4, 1, 0xCAFEF00D))
    ) == WriteResult(bank=1, crc32=0xCAFEF00D)
    assert decode_commit_reply(one_frame(encode_commit_reply(5, 1, 17))) == CommitResult(1, 17)
    state = DeviceState(
        active_bank=1,
        active_valid=True,
        inactive_valid=False,
        staged=True,
        commit_count=3,
        last_error=Status.BUSY,
    )
    frame = one_frame(encode_status_reply(6, state))
    assert frame.payload == bytes([0, 1, 0x05]) + struct.pack("<I", 3) + bytes([9])
    assert decode_status_reply(frame) == state


def test_error_reply_raises_a_named_status() -> None:
    frame = one_frame(encode_error_reply(9, Command.COMMIT, Status.VERIFY_FAILED))
    with pytest.raises(DeviceStatusError) as caught:
        decode_commit_reply(frame, sequence=9)
    error = caught.value
    assert (error.code, error.name) == (0x06, "VERIFY_FAILED")
    assert error.description == STATUS_DESCRIPTIONS[Status.VERIFY_FAILED]


def test_nack_for_an_untrusted_frame_is_accepted_by_every_reply_decoder() -> None:
    frame = one_frame(encode_error_reply(4, Command.ERROR, Status.BAD_CRC))
    assert frame.command == 0xFF
    for decoder in (decode_identify_reply, decode_status_reply, decode_commit_reply):
        with pytest.raises(DeviceStatusError, match="BAD_CRC"):
            decoder(frame, sequence=4)


def test_bad_version_reply_names_the_supported_version() -> None:
    frame = one_frame(encode_error_reply(1, Command.IDENTIFY, Status.BAD_VERSION))
    assert frame.payload == bytes([Status.BAD_VERSION, 1])


def test_reply_checks_sequence_command_and_version() -> None:
    frame = one_frame(encode_status_reply(6, DeviceState(0, True, True, False, 0, 0)))
    with pytest.raises(EchoError) as caught:
        decode_status_reply(frame, sequence=7)
    assert caught.value.field == "sequence"
    with pytest.raises(EchoError) as command:
        decode_commit_reply(frame)
    assert command.value.field == "command"
    with pytest.raises(UnsupportedVersionError):
        decode_status_reply(Frame(frame.command, 6, frame.payload, version=2))
    with pytest.raises(PayloadError, match="no status"):
        decode_status_reply(Frame(frame.command, 6, b""))
    with pytest.raises(PayloadError, match="expected 7"):
        decode_status_reply(Frame(frame.command, 6, frame.payload + b"\x00"))
    with pytest.raises(ValueError):
        encode_error_reply(1, Command.STATUS, Status.OK)


def test_unknown_status_code_is_still_a_status_error() -> None:
    error = status_error(0x77)
    assert (error.code, error.name) == (0x77, "UNKNOWN_STATUS")
    assert all(description for description in STATUS_DESCRIPTIONS.values())
    assert set(STATUS_DESCRIPTIONS) == set(Status)


def test_identify_reply_rejects_malformed_strings() -> None:
    payload = bytearray(one_frame(encode_identify_reply(1, IDENTITY)).payload)
    too_long = bytearray(payload)
    too_long[7] = 65
    with pytest.raises(PayloadError, match="over 64"):
        decode_identify_reply(Frame(0x81, 1, bytes(too_long)))
    with pytest.raises(PayloadError, match="ends inside"):
        decode_identify_reply(Frame(0x81, 1, bytes(payload[:12])))
    with pytest.raises(PayloadError, match="trailing"):
        decode_identify_reply(Frame(0x81, 1, bytes(payload) + b"x"))
    bad_utf8 = bytearray(payload)
    bad_utf8[8] = 0xFF
    with pytest.raises(PayloadError, match="UTF-8"):
        decode_identify_reply(Frame(0x81, 1, bytes(bad_utf8)))
    with pytest.raises(ValueError, match="over 64"):
        encode_identify_reply(1, DeviceIdentity("v" * 65, "m", "s"))


REPLY_DECODERS = [
    decode_identify_reply,
    decode_read_parameters_reply,
    decode_write_parameters_reply,
    decode_commit_reply,
    decode_status_reply,
]


@settings(max_examples=100)
@given(
    frame=st.builds(
        Frame,
        command=st.sampled_from([0x81, 0x82, 0x83, 0x84, 0x85, 0xFF, 0x01, 0x00]),
        sequence=st.integers(0, 255),
        payload=st.one_of(
            st.binary(max_size=200),
            st.binary(max_size=200).map(lambda tail: b"\x00" + tail),
            st.binary(min_size=160, max_size=200).map(lambda tail: b"\x00\x01" + tail),
        ),
        version=st.sampled_from([1, 1, 1, 0, 2]),
    ),
    sequence=st.one_of(st.none(), st.integers(0, 255)),
)
def test_every_reply_decoder_gives_a_value_or_a_protocol_error(
    frame: Frame, sequence: int | None
) -> None:
    for decoder in REPLY_DECODERS:
        with contextlib.suppress(ProtocolError):
            decoder(frame, sequence=sequence)
