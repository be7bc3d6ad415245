"""Looking Glass Gen1 HID codec: byte tables, round trips, and decoders that never misbehave."""

from __future__ import annotations

import json
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_protocols.errors import (
    EchoError,
    FrameError,
    LengthHeaderError,
    PageEchoError,
    PayloadError,
    ProtocolError,
    RetriesExhaustedError,
)
from firmware_protocols.looking_glass_hid import (
    MAX_JSON_LENGTH,
    PAGE_SIZE,
    REPLY_SIZE,
    CalibrationReader,
    Gen1Button,
    PageReply,
    ReadStep,
    ReplyAssembler,
    decode_calibration_json,
    decode_length_header,
    decode_page_reply,
    decode_read_page_request,
    encode_calibration_json,
    encode_eeprom_image,
    encode_page_reply,
    encode_read_page_request,
    pages_needed,
)

CALIBRATION = {
    "configVersion": "1.0",
    "serial": "LKG-2K-04409",
    "pitch": {"value": 49.825218200683597},
    "slope": {"value": 5.2160325050354},
    "center": {"value": 0.5853182673454285},
    "viewCone": {"value": 40.0},
    "invView": {"value": 1.0},
    "DPI": {"value": 338.0},
    "screenW": {"value": 2560.0},
    "screenH": {"value": 1600.0},
    "flipImageX": {"value": 0.0},
}


def pages_of(image: bytes) -> list[bytes]:
    return [image[start : start + PAGE_SIZE] for start in range(0, len(image), PAGE_SIZE)]


# ---------------------------------------------------------------------------------- requests


@pytest.mark.parametrize(
    ("page", "head"),
    [
        (0, "00000000"),
        (1, "00000001"),
        (0x0102, "00000102"),
        (0xFFFF, "0000ffff"),
    ],
)
def test_read_request_bytes(page: int, head: str) -> None:
    request = encode_read_page_request(page)
    assert len(request) == 68
    assert request[:4].hex() == head
    assert request[4:] == bytes(64)
    assert decode_read_page_request(request) == page


@pytest.mark.parametrize("page", [-1, 0x10000])
def test_read_request_rejects_page_out_of_range(page: int) -> None:
    with pytest.raises(ValueError, match="outside"):
        encode_read_page_request(page)


def test_read_request_decoder_rejects_malformed() -> None:
    good = encode_read_page_request(3)
    with pytest.raises(FrameError, match="67 bytes"):
        decode_read_page_request(good[:-1])
    with pytest.raises(FrameError, match="report id"):
        decode_read_page_request(b"\x01" + good[1:])
    with pytest.raises(EchoError) as caught:
        decode_read_page_request(good[:1] + b"\x07" + good[2:])
    assert caught.value.field == "command"
    assert caught.value.actual == 7


# ---------------------------------------------------------------------------------- replies


def test_page_reply_bytes_and_round_trip() -> None:
    eeprom = bytes(range(256)) * 2
    reply = encode_page_reply(Gen1Button.LEFT | Gen1Button.CIRCLE, 2, eeprom)
    assert reply[:4] == bytes([0x0A, 0x00, 0x00, 0x02])
    assert reply[4:] == eeprom[128:192]
    decoded = decode_page_reply(reply, expected_page=2)
    assert decoded == PageReply(buttons=0x0A, page=2, data=eeprom[128:192])
    assert Gen1Button(decoded.buttons) == Gen1Button.LEFT | Gen1Button.CIRCLE


def test_page_reply_past_the_image_reads_erased() -> None:
    reply = encode_page_reply(0, 5, b"\x12" * 300)  # page 4 is partly stored, page 5 not at all
    assert reply[4:] == b"\xff" * 64
    partial = encode_page_reply(0, 4, b"\x12" * 300)
    assert partial[4:] == b"\x12" * 44 + b"\xff" * 20


def test_page_reply_wrong_page_is_a_page_echo_error() -> None:
    reply = encode_page_reply(0, 1, bytes(128))
    with pytest.raises(PageEchoError) as caught:
        decode_page_reply(reply, expected_page=0)
    assert (caught.value.expected, caught.value.actual) == (0, 1)
    assert caught.value.raw == reply


def test_page_reply_wrong_command_echo_and_size() -> None:
    reply = bytearray(encode_page_reply(0, 0, bytes(64)))
    reply[1] = 0x01
    with pytest.raises(EchoError) as caught:
        decode_page_reply(bytes(reply), expected_page=0)
    assert not isinstance(caught.value, PageEchoError)
    assert caught.value.field == "command"
    with pytest.raises(FrameError, match="64 bytes"):
        decode_page_reply(bytes(reply[:64]), expected_page=0)


# ---------------------------------------------------------------------------------- assembler


def test_assembler_whole_and_split_replies() -> None:
    reply = encode_page_reply(0, 0, bytes(range(64)))
    assembler = ReplyAssembler()
    assert assembler.feed(reply) == [reply]
    assert assembler.feed(reply[:64]) == []
    assert assembler.pending == 64
    assert assembler.feed(b"") == []
    assert assembler.feed(reply[64:]) == [reply]
    assert assembler.pending == 0


def test_assembler_discards_orphan_head() -> None:
    old = encode_page_reply(0, 1, bytes(range(128)))
    new = encode_page_reply(0, 1, bytes(range(64, 192)))
    assembler = ReplyAssembler()
    assembler.feed(old[:64])  # the tail of this reply was lost
    assert assembler.feed(new[:64]) == []
    assert assembler.feed(new[64:]) == [new]
    assert assembler.discarded_bytes == 64


def test_assembler_discards_orphan_tail_before_a_whole_reply() -> None:
    reply = encode_page_reply(0, 0, bytes(64))
    assembler = ReplyAssembler()
    assembler.feed(b"\x00\x00\x00\x00")
    assert assembler.feed(reply) == [reply]
    assert assembler.discarded_bytes == 4


def test_assembler_discards_orphan_tail_before_a_split_reply() -> None:
    reply = encode_page_reply(0, 0, bytes(64))
    assembler = ReplyAssembler()
    # Four zero bytes would pass as the header of a page-0 reply if joined to the next head.
    assert assembler.feed(b"\x00\x00\x00\x00") == []
    assert assembler.feed(reply[:64]) == []
    assert assembler.feed(reply[64:]) == [reply]
    assert assembler.discarded_bytes == 4


def test_assembler_reset() -> None:
    assembler = ReplyAssembler()
    assembler.feed(bytes(66))
    assembler.reset()
    assert assembler.pending == 0
    assert assembler.discarded_bytes == 66


# ---------------------------------------------------------------------------------- EEPROM layout


@pytest.mark.parametrize(
    ("header", "length"),
    [
        ("00000001", 1),
        ("00000190", 400),
        ("00010000", MAX_JSON_LENGTH),
    ],
)
def test_length_header_values(header: str, length: int) -> None:
    assert decode_length_header(bytes.fromhex(header) + bytes(60)) == length


@pytest.mark.parametrize(
    ("header", "problem"),
    [
        ("ffffffff", "erased"),
        ("00000000", "is 0"),
        ("00010001", "bound"),
        ("7fffffff", "bound"),
    ],
)
def test_length_header_rejects(header: str, problem: str) -> None:
    with pytest.raises(LengthHeaderError, match=problem) as caught:
        decode_length_header(bytes.fromhex(header))
    assert caught.value.length == int(header, 16)
    assert caught.value.maximum == MAX_JSON_LENGTH


def test_length_header_needs_four_bytes() -> None:
    with pytest.raises(PayloadError):
        decode_length_header(b"\x00\x00\x01")


def test_length_header_custom_bound() -> None:
    with pytest.raises(LengthHeaderError):
        decode_length_header(struct.pack(">I", 2000), max_length=1024)


@pytest.mark.parametrize(
    ("length", "pages"), [(0, 1), (1, 1), (60, 1), (61, 2), (124, 2), (125, 3), (65536, 1025)]
)
def test_pages_needed(length: int, pages: int) -> None:
    assert pages_needed(length) == pages


def test_pages_needed_rejects_negative() -> None:
    with pytest.raises(ValueError):
        pages_needed(-1)


def test_eeprom_image_layout() -> None:
    text = b'{"a":1}'
    image = encode_eeprom_image(text)
    assert image == b"\x00\x00\x00\x07" + text + b"\xff" * (64 - 11)
    with pytest.raises(ValueError):
        encode_eeprom_image(b"")
    with pytest.raises(ValueError):
        encode_eeprom_image(b"x" * (MAX_JSON_LENGTH + 1))


def test_calibration_round_trip_is_exact() -> None:
    text = encode_calibration_json(CALIBRATION)
    image = encode_eeprom_image(text)
    assert len(image) == pages_needed(len(text)) * 64
    decoded = decode_calibration_json(pages_of(image))
    assert decoded == CALIBRATION
    assert decoded["pitch"]["value"] == 49.825218200683597


def test_calibration_json_extra_pages_are_ignored() -> None:
    image = encode_eeprom_image(b'{"a":1}')
    assert decode_calibration_json([*pages_of(image), b"\x00" * 64]) == {"a": 1}


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        (b"\xff\xfe{}", "not UTF-8"),
        (b'{"a":', "does not parse"),
        (b"[1, 2]", "a list, expected an object"),
        (b'"text"', "a str"),
        (b'{"a": NaN}', "not strict JSON"),
        (b'{"a": 1, "a": 2}', "duplicate key"),
        (b"[" * 5000 + b"]" * 5000, "not strict JSON"),
    ],
)
def test_calibration_json_rejects(text: bytes, problem: str) -> None:
    with pytest.raises(PayloadError, match=problem) as caught:
        decode_calibration_json(pages_of(encode_eeprom_image(text)))
    assert caught.value.field == "json"


def test_calibration_json_rejects_deep_nesting_near_the_bound() -> None:
    text = b"[" * 30000 + b"]" * 30000
    with pytest.raises(PayloadError):
        decode_calibration_json(pages_of(encode_eeprom_image(text)))


def test_calibration_json_rejects_missing_and_odd_pages() -> None:
    image = encode_eeprom_image(json.dumps({"k": "x" * 100}).encode())
    with pytest.raises(PayloadError, match="spans 2 pages, only 1"):
        decode_calibration_json(pages_of(image)[:1])
    with pytest.raises(PayloadError, match="expected 64"):
        decode_calibration_json([image[:64], image[64:100]])
    with pytest.raises(PayloadError, match="no EEPROM pages"):
        decode_calibration_json([])
    with pytest.raises(LengthHeaderError):
        decode_calibration_json([b"\xff" * 64])


def test_encode_calibration_json_refuses_nan_and_oversize() -> None:
    with pytest.raises(ValueError):
        encode_calibration_json({"a": float("nan")})
    with pytest.raises(ValueError, match="over"):
        encode_calibration_json({"a": "x" * MAX_JSON_LENGTH})


# ---------------------------------------------------------------------------------- reader


def serve(reader: CalibrationReader, image: bytes, replies: dict[int, list[bytes | None]]) -> None:
    """Answer the reader's requests from ``image``; ``replies[page]`` scripts odd answers first."""
    while not reader.done:
        page = decode_read_page_request(reader.request())
        scripted = replies.get(page)
        answer = scripted.pop(0) if scripted else encode_page_reply(0, page, image)
        if answer is None:
            reader.timed_out()
        else:
            reader.accept(answer)


def test_reader_reads_each_page_twice_by_default() -> None:
    image = encode_eeprom_image(encode_calibration_json(CALIBRATION))
    reader = CalibrationReader()
    serve(reader, image, {})
    assert reader.calibration() == CALIBRATION
    assert reader.pages_total == len(image) // 64
    assert reader.requests_sent == 2 * reader.pages_total
    assert reader.next_page is None


def test_reader_single_read_mode() -> None:
    image = encode_eeprom_image(b'{"a":1}')
    reader = CalibrationReader(confirm_reads=1)
    serve(reader, image, {})
    assert reader.requests_sent == 1
    assert reader.calibration() == {"a": 1}


def test_reader_rereads_a_page_whose_copies_differ() -> None:
    image = encode_eeprom_image(encode_calibration_json(CALIBRATION))
    flipped = bytearray(encode_page_reply(0, 1, image))
    flipped[10] ^= 0x04  # inside the JSON text: would parse, and be wrong
    reader = CalibrationReader()
    steps = []
    page = decode_read_page_request(reader.request())
    steps.append(reader.accept(encode_page_reply(0, page, image)))
    reader.request()
    steps.append(reader.accept(encode_page_reply(0, page, image)))
    reader.request()
    steps.append(reader.accept(bytes(flipped)))
    reader.request()
    steps.append(reader.accept(encode_page_reply(0, 1, image)))
    reader.request()
    steps.append(reader.accept(encode_page_reply(0, 1, image)))
    assert steps == [
        ReadStep.CONFIRMING,
        ReadStep.PAGE_DONE,
        ReadStep.CONFIRMING,
        ReadStep.CONFIRMING,
        ReadStep.PAGE_DONE,
    ]
    serve(reader, image, {})
    assert reader.calibration() == CALIBRATION


def test_reader_discards_wrong_echo_and_survives_timeouts() -> None:
    image = encode_eeprom_image(encode_calibration_json(CALIBRATION))
    reader = CalibrationReader()
    serve(reader, image, {0: [None, encode_page_reply(0, 3, image), None], 2: [b"\x00" * 64]})
    assert reader.calibration() == CALIBRATION


def test_reader_gives_up_after_its_budget() -> None:
    reader = CalibrationReader(confirm_reads=2, retries_per_page=1)
    reader.request()
    reader.timed_out()
    reader.request()
    reader.timed_out()
    reader.request()
    with pytest.raises(RetriesExhaustedError, match="never replied") as caught:
        reader.timed_out()
    assert (caught.value.page, caught.value.attempts, caught.value.timeouts) == (0, 3, 3)


def test_reader_budget_counts_echo_errors() -> None:
    image = encode_eeprom_image(b'{"a":1}')
    reader = CalibrationReader(confirm_reads=1, retries_per_page=1)
    assert reader.accept(encode_page_reply(0, 9, image)) is ReadStep.DISCARDED
    with pytest.raises(RetriesExhaustedError, match="page") as caught:
        reader.accept(encode_page_reply(0, 9, image))
    assert caught.value.timeouts == 0
    assert isinstance(caught.value.__cause__, PageEchoError)


def test_reader_stops_at_a_bad_length_header() -> None:
    reader = CalibrationReader()
    erased = encode_page_reply(0, 0, b"")
    reader.accept(erased)
    with pytest.raises(LengthHeaderError, match="erased"):
        reader.accept(erased)


def test_reader_refuses_misuse() -> None:
    with pytest.raises(ValueError):
        CalibrationReader(confirm_reads=0)
    with pytest.raises(ValueError):
        CalibrationReader(retries_per_page=-1)
    reader = CalibrationReader()
    with pytest.raises(RuntimeError):
        reader.calibration()
    serve(reader, encode_eeprom_image(b"{}"), {})
    with pytest.raises(RuntimeError):
        reader.request()


# ---------------------------------------------------------------------------------- properties


@given(data=st.binary(max_size=200), page=st.integers(0, 0xFFFF))
def test_decode_page_reply_gives_a_value_or_a_protocol_error(data: bytes, page: int) -> None:
    try:
        reply = decode_page_reply(data, page)
    except ProtocolError:
        return
    assert reply.page == page
    assert len(reply.data) == 64


@given(data=st.binary(max_size=100))
def test_decode_read_page_request_gives_a_value_or_a_protocol_error(data: bytes) -> None:
    try:
        page = decode_read_page_request(data)
    except ProtocolError:
        return
    assert 0 <= page <= 0xFFFF


@given(data=st.binary(max_size=16))
def test_decode_length_header_gives_a_bounded_value_or_a_protocol_error(data: bytes) -> None:
    try:
        length = decode_length_header(data)
    except ProtocolError:
        return
    assert 1 <= length <= MAX_JSON_LENGTH


@given(pages=st.lists(st.binary(min_size=0, max_size=70), max_size=6))
def test_decode_calibration_json_gives_an_object_or_a_protocol_error(pages: list[bytes]) -> None:
    try:
        value = decode_calibration_json(pages)
    except ProtocolError:
        return
    assert isinstance(value, dict)


@given(
    length=st.integers(1, 64 * 6 - 4),
    body=st.binary(min_size=64 * 6, max_size=64 * 6),
)
def test_decode_calibration_json_on_plausible_headers(length: int, body: bytes) -> None:
    image = struct.pack(">I", length) + body[4:]
    try:
        value = decode_calibration_json(pages_of(image))
    except ProtocolError:
        return
    assert isinstance(value, dict)


@given(
    calibration=st.dictionaries(
        st.text(max_size=8),
        st.one_of(
            st.floats(allow_nan=False, allow_infinity=False),
            st.integers(-(2**40), 2**40),
            st.text(max_size=20),
            st.booleans(),
            st.none(),
        ),
        max_size=12,
    )
)
def test_calibration_round_trip_property(calibration: dict[str, object]) -> None:
    image = encode_eeprom_image(encode_calibration_json(calibration))
    assert decode_calibration_json(pages_of(image)) == calibration


@given(chunks=st.lists(st.binary(max_size=140), max_size=20))
def test_assembler_never_raises_and_emits_only_whole_chunks(chunks: list[bytes]) -> None:
    assembler = ReplyAssembler()
    for chunk in chunks:
        for reply in assembler.feed(chunk):
            assert len(reply) >= REPLY_SIZE
        assert assembler.pending < REPLY_SIZE


@given(
    split=st.lists(st.sampled_from([68, 64]), min_size=1, max_size=8),
    orphans=st.lists(st.sampled_from([b"", b"\x01" * 4, b"\x02" * 64]), min_size=8, max_size=8),
)
def test_assembler_recovers_every_reply_after_orphans(
    split: list[int], orphans: list[bytes]
) -> None:
    assembler = ReplyAssembler()
    for index, first in enumerate(split):
        reply = encode_page_reply(0, index, bytes(range(index, index + 64)))
        assembler.reset()
        if orphans[index]:
            assembler.feed(orphans[index])
        got = assembler.feed(reply[:first])
        if first < REPLY_SIZE:
            got += assembler.feed(reply[first:])
        assert decode_page_reply(got[-1], index) == decode_page_reply(reply, index)


@settings(max_examples=200)
@given(answers=st.lists(st.one_of(st.none(), st.binary(min_size=60, max_size=72)), max_size=300))
def test_reader_on_garbage_ends_with_a_value_or_a_protocol_error(
    answers: list[bytes | None],
) -> None:
    reader = CalibrationReader(retries_per_page=2)
    feed = iter(answers)
    # Bounded: every answer uses one attempt at most, and the script is finite.
    try:
        while not reader.done:
            reader.request()
            answer = next(feed, None)
            if answer is None:
                reader.timed_out()
            else:
                reader.accept(answer)
        assert isinstance(reader.calibration(), dict)
    except ProtocolError:
        pass
