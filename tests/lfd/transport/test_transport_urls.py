"""Device URLs: what parses to what, what is refused and why, and that str() round-trips."""

from __future__ import annotations

import dataclasses

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfd.errors import InvalidUrlError
from lfd.transport import (
    SCHEMES,
    DeviceUrl,
    FileUrl,
    HidUrl,
    SerialUrl,
    UsbUrl,
    VirtualUrl,
    VolumeUrl,
    parse_device_url,
)

# (text, expected object, canonical text)
VALID = [
    ("hid://04d8:ef7e", HidUrl(0x04D8, 0xEF7E), "hid://04d8:ef7e"),
    ("HID://04D8:EF7E?serial=C", HidUrl(0x04D8, 0xEF7E, serial="C"), "hid://04d8:ef7e?serial=C"),
    ("hid://4d8:ef7e", HidUrl(0x04D8, 0xEF7E), "hid://04d8:ef7e"),
    ("hid:///dev/hidraw3", HidUrl(path="/dev/hidraw3"), "hid:///dev/hidraw3"),
    (
        "hid://04d8:ef7e?backend=libusb&serial=A%20B",
        HidUrl(0x04D8, 0xEF7E, serial="A B", backend="libusb"),
        "hid://04d8:ef7e?serial=A%20B&backend=libusb",
    ),
    ("hid://?path=1-2%3A1.0", HidUrl(path="1-2:1.0"), "hid://?path=1-2%3A1.0"),
    ("usb://04d8:ef7e", UsbUrl(0x04D8, 0xEF7E), "usb://04d8:ef7e"),
    (
        "usb://04d8:ef7e?interface=2&serial=X",
        UsbUrl(0x04D8, 0xEF7E, serial="X", interface=2),
        "usb://04d8:ef7e?serial=X&interface=2",
    ),
    (
        "usb://04d8:ef7e?bus=1&address=7",
        UsbUrl(0x04D8, 0xEF7E, bus=1, address=7),
        "usb://04d8:ef7e?bus=1&address=7",
    ),
    (
        "serial:///dev/ttyACM0?baud=115200",
        SerialUrl("/dev/ttyACM0", baudrate=115200),
        "serial:///dev/ttyACM0?baud=115200",
    ),
    (
        "serial://COM3?parity=e&stopbits=1.5&bytesize=7&rtscts=yes&xonxoff=0",
        SerialUrl("COM3", parity="E", stopbits=1.5, bytesize=7, rtscts=True, xonxoff=False),
        "serial://COM3?bytesize=7&parity=E&stopbits=1.5&rtscts=true&xonxoff=false",
    ),
    ("loop://", SerialUrl("loop://"), "loop://"),
    ("loop://?baud=9600", SerialUrl("loop://", baudrate=9600), "loop://?baud=9600"),
    ("socket://127.0.0.1:7777", SerialUrl("socket://127.0.0.1:7777"), "socket://127.0.0.1:7777"),
    ("socket://[::1]:80", SerialUrl("socket://[::1]:80"), "socket://[::1]:80"),
    ("rfc2217://ser2net:2217", SerialUrl("rfc2217://ser2net:2217"), "rfc2217://ser2net:2217"),
    ("virtual://panel-1", VirtualUrl("panel-1"), "virtual://panel-1"),
    ("volume:///media/LKG", VolumeUrl("/media/LKG"), "volume:///media/LKG"),
    (
        "file:///tmp/my%20panel/visual.json",
        FileUrl("/tmp/my panel/visual.json"),
        "file:///tmp/my%20panel/visual.json",
    ),
    ("file:///C:/LKG_calibration/visual.json", FileUrl("C:/LKG_calibration/visual.json"),
     "file:///C:/LKG_calibration/visual.json"),
    ("  virtual://x  ", VirtualUrl("x"), "virtual://x"),
]  # fmt: skip


@pytest.mark.parametrize(("text", "expected", "canonical"), VALID)
def test_valid_urls_parse_and_print_canonically(
    text: str, expected: DeviceUrl, canonical: str
) -> None:
    url = parse_device_url(text)
    assert url == expected
    assert str(url) == canonical
    assert parse_device_url(canonical) == expected


# (text, words the message must contain)
INVALID = [
    ("", "expected scheme://"),
    ("04d8:ef7e", "expected scheme://"),
    ("bluetooth://aa:bb", "unknown scheme 'bluetooth'"),
    ("hid://", "expected hid://VID:PID"),
    ("hid://04d8", "expected VID:PID"),
    ("hid://0x04d8:ef7e", "expected VID:PID"),
    ("hid://04d8:ef7e0", "expected VID:PID"),
    ("hid://g4d8:ef7e", "expected VID:PID"),
    ("hid://04d8:ef7e?colour=red", "unknown option 'colour' for hid://"),
    ("hid://04d8:ef7e?serial=A&serial=B", "'serial' given twice"),
    ("hid://04d8:ef7e?serial=", "'serial' has an empty value"),
    ("hid://04d8:ef7e?serial", "not key=value"),
    ("hid://04d8:ef7e?backend=bluez", "unknown HID backend 'bluez'"),
    ("hid:///dev/hidraw0?path=/dev/hidraw1", "a device path in the URL and a path= option"),
    ("usb://04d8:ef7e?interface=256", "interface 256 is out of range"),
    ("usb://04d8:ef7e?interface=two", "'interface' must be a non-negative integer"),
    ("usb://04d8:ef7e?address=0", "address 0 is out of range"),
    ("usb:///dev/bus/usb/001/002", "expected VID:PID"),
    ("serial://", "expected serial:///dev/ttyXXX"),
    ("serial:///dev/ttyACM0?baud=0", "positive integer"),
    ("serial:///dev/ttyACM0?baud=-9600", "positive integer"),
    ("serial:///dev/ttyACM0?baud=fast", "positive integer"),
    ("serial:///dev/ttyACM0?baud=١٢٣", "positive integer"),
    ("serial:///dev/ttyACM0?speed=9600", "unknown option 'speed' for serial://"),
    ("serial:///dev/ttyACM0?parity=X", "parity must be one of"),
    ("serial:///dev/ttyACM0?stopbits=3", "stopbits must be 1, 1.5 or 2"),
    ("serial:///dev/ttyACM0?bytesize=9", "bytesize 9 is out of range"),
    ("serial:///dev/ttyACM0?rtscts=maybe", "must be true or false"),
    ("serial://loop://", "write loop:// or socket:// directly"),
    ("loop://somewhere", "loop:// takes no host or path"),
    ("socket://localhost", "expected host:port"),
    ("socket://localhost:0", "TCP port 0 is out of range"),
    ("socket://localhost:70000", "TCP port 70000 is out of range"),
    ("virtual://", "a virtual channel name"),
    ("virtual://a/b", "a virtual channel name"),
    ("virtual://x?name=y", "unknown option 'name' for virtual:// (valid: none)"),
    ("volume://media/LKG", "needs an absolute path"),
    ("file://visual.json", "needs an absolute path"),
    ("file:///x%FF", "not UTF-8"),
]


@pytest.mark.parametrize(("text", "words"), INVALID)
def test_invalid_urls_raise_invalid_url_error_naming_the_problem(text: str, words: str) -> None:
    with pytest.raises(InvalidUrlError) as caught:
        parse_device_url(text)
    assert words in str(caught.value)
    assert caught.value.url == text
    assert isinstance(caught.value, ValueError)


def test_every_scheme_has_a_valid_example() -> None:
    assert {parse_device_url(text).scheme for text, _, _ in VALID} == set(SCHEMES)


def test_urls_are_frozen_hashable_and_parse_is_idempotent_on_objects() -> None:
    url = parse_device_url("hid://04d8:ef7e?serial=C")
    with pytest.raises(dataclasses.FrozenInstanceError):
        url.serial = "D"  # type: ignore[misc]
    assert len({url, parse_device_url(str(url))}) == 1
    assert parse_device_url(url) is url
    assert dataclasses.replace(url, serial="D") == HidUrl(0x04D8, 0xEF7E, serial="D")


def test_constructing_an_invalid_url_directly_is_refused_too() -> None:
    with pytest.raises(InvalidUrlError, match=r"not in 0\.\.0xFFFF"):
        HidUrl(0x10000, 1)
    with pytest.raises(InvalidUrlError, match="both vendor and product id"):
        HidUrl(0x04D8, None)
    with pytest.raises(InvalidUrlError, match="baud 0 is out of range"):
        SerialUrl("/dev/ttyS0", baudrate=0)
    with pytest.raises(InvalidUrlError, match="not supported"):
        SerialUrl("spy:///dev/ttyS0")


def test_parse_refuses_non_strings_with_type_error() -> None:
    with pytest.raises(TypeError):
        parse_device_url(1234)  # type: ignore[arg-type]


# -- properties ------------------------------------------------------------------------

URL_ALPHABET = st.sampled_from(
    [*"abcxyz0123456789ABCDEF:/?&=%.-_+# \\[]@", "%20", "%3A", "%FF", "é", "\n"]
)
URLISH_TEXT = st.one_of(
    st.text(),
    st.builds(
        lambda scheme, rest: scheme + rest,
        st.sampled_from([*sorted(SCHEMES), "HID://", "Serial://", "x://", ""]).map(
            lambda s: s if s.endswith("://") or not s else s + "://"
        ),
        st.lists(URL_ALPHABET, max_size=30).map("".join),
    ),
)


@settings(max_examples=600, deadline=None)
@given(URLISH_TEXT)
def test_any_string_either_parses_and_round_trips_or_raises_invalid_url_error(text: str) -> None:
    try:
        url = parse_device_url(text)
    except InvalidUrlError as error:
        assert error.url == text
        return
    again = parse_device_url(str(url))
    assert again == url
    assert str(again) == str(url)


HEX_ID = st.integers(0, 0xFFFF)
TEXT_VALUE = st.text(min_size=1, max_size=12)
PATH = st.lists(st.text(min_size=1, max_size=6).filter(lambda s: "/" not in s), min_size=1).map(
    lambda parts: "/" + "/".join(parts)
)
STRUCTURED_URLS = st.one_of(
    st.builds(HidUrl, HEX_ID, HEX_ID, st.none() | TEXT_VALUE, st.none() | TEXT_VALUE,
              st.none() | st.sampled_from(["hidraw", "libusb", "native"])),
    st.builds(lambda path, serial: HidUrl(path=path, serial=serial), PATH, st.none() | TEXT_VALUE),
    st.builds(UsbUrl, HEX_ID, HEX_ID, st.none() | TEXT_VALUE, st.none() | st.integers(0, 255),
              st.none() | st.integers(0, 255), st.none() | st.integers(1, 127)),
    st.builds(SerialUrl, PATH | st.sampled_from(["COM3", "loop://", "socket://h:1"]),
              st.none() | st.integers(1, 4_000_000), st.none() | st.integers(5, 8),
              st.none() | st.sampled_from("NEOMS"), st.none() | st.sampled_from([1, 1.5, 2]),
              st.none() | st.booleans(), st.none() | st.booleans()),
    st.builds(VirtualUrl, st.from_regex(r"[A-Za-z0-9][A-Za-z0-9._-]{0,15}", fullmatch=True)),
    st.builds(VolumeUrl, PATH),
    st.builds(FileUrl, PATH),
)  # fmt: skip


@settings(max_examples=400, deadline=None)
@given(STRUCTURED_URLS)
def test_every_url_object_round_trips_through_its_text(url: DeviceUrl) -> None:
    assert parse_device_url(str(url)) == url
