"""Device URLs: every device lfd talks to is addressed by a URL.

:func:`parse_device_url` turns a string into one frozen dataclass per kind of address, and
``str(url)`` turns it back (``parse_device_url(str(url)) == url`` for every URL, and the text
is the same for text already in canonical form: lowercase scheme, four-digit lowercase hex ids,
options in the documented order).

=================================================  =========================================
URL                                                Class and meaning
=================================================  =========================================
``hid://04d8:ef7e``                                :class:`HidUrl`: a HID device by vendor and
``hid://04d8:ef7e?serial=C&backend=hidraw``        product id (hex), optionally its serial and
``hid:///dev/hidraw3``                             the hidapi backend; or by device path
``hid://04d8:ef7e?path=1-2%3A1.0``                 (any hidapi path, percent-encoded)
``usb://04d8:ef7e``                                :class:`UsbUrl`: a raw USB device through
``usb://04d8:ef7e?serial=C&interface=2``           libusb; optionally by serial, interface,
``usb://04d8:ef7e?bus=1&address=7``                bus number and device address
``serial:///dev/ttyACM0?baud=115200``              :class:`SerialUrl`: a serial port, with
``serial://COM3?baud=9600&parity=E``               line settings as options
``loop://``, ``socket://host:port``,               :class:`SerialUrl` too: pyserial's own URL
``rfc2217://host:port``                            handlers, passed to ``serial_for_url``
``virtual://panel-1``                              :class:`VirtualUrl`: an in-process channel
``volume:///media/LKG``                            :class:`VolumeUrl`: a mounted drive holding
                                                   ``LKG_calibration/visual.json``
``file:///path/to/visual.json``                    :class:`FileUrl`: a calibration file
=================================================  =========================================

pyserial's ``loop://``, ``socket://`` and ``rfc2217://`` are accepted *as they are* (not as
``serial+loop://``): they are the URLs pyserial users already know, and nothing else in lfd
claims those schemes. pyserial's other handlers (``spy://``, ``alt://``, ``hwgrep://``) are
not accepted; lfd has its own meaning planned for ``spy://``.

Options are ``?key=value`` pairs joined by ``&``; keys and values are percent-decoded. An
unknown scheme, an unknown or repeated option, or a malformed value is an
:class:`~lfd.errors.InvalidUrlError` naming it.

Public API
----------
parse_device_url, DeviceUrl, HidUrl, UsbUrl, SerialUrl, VirtualUrl, VolumeUrl, FileUrl,
SCHEMES, HID_BACKENDS

References
----------
.. [1] pyserial, ``serial/__init__.py`` (``serial_for_url``) and ``serial/urlhandler/``.
.. [2] pyvisa, ``pyvisa/rname.py`` (one dataclass per resource name).
"""

from __future__ import annotations

import re
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar
from urllib.parse import quote, unquote

from lfd.errors import InvalidUrlError

__all__ = [
    "HID_BACKENDS",
    "SCHEMES",
    "DeviceUrl",
    "FileUrl",
    "HidUrl",
    "SerialUrl",
    "UsbUrl",
    "VirtualUrl",
    "VolumeUrl",
    "parse_device_url",
]

#: hidapi backends a ``hid://`` URL may ask for: ``hidraw`` (Linux kernel hidraw nodes; keeps
#: the kernel driver, so a panel's buttons stay a joystick), ``libusb`` (detaches the kernel
#: driver) and ``native`` (macOS IOKit, Windows hid.dll: the only one there).
HID_BACKENDS: tuple[str, ...] = ("hidraw", "libusb", "native")

_SCHEME_PATTERN = re.compile(r"([A-Za-z][A-Za-z0-9+.-]*)://(.*)", re.DOTALL)
_HEX_ID_PATTERN = re.compile(r"[0-9A-Fa-f]{1,4}")
_ASCII_INT_PATTERN = re.compile(r"[0-9]+")
_VIRTUAL_NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
_HOST_PORT_PATTERN = re.compile(r"(?P<host>[^:/?#\s]+|\[[0-9A-Fa-f:.]+\]):(?P<port>[0-9]+)")
_WINDOWS_DRIVE_PATH = re.compile(r"[A-Za-z]:[/\\]")
_DRIVE_IN_URL = re.compile(r"/[A-Za-z]:[/\\]")
_TRUE_WORDS = frozenset({"1", "true", "yes", "on"})
_FALSE_WORDS = frozenset({"0", "false", "no", "off"})
_PARITIES = ("N", "E", "O", "M", "S")
_STOPBITS = (1.0, 1.5, 2.0)


class DeviceUrl(ABC):
    """Base of the URL classes; ``str(url)`` is the canonical text of the URL."""

    __slots__ = ()

    #: Schemes this class parses.
    SCHEMES: ClassVar[tuple[str, ...]] = ()
    #: Option names this class accepts, in the order ``str()`` writes them.
    OPTIONS: ClassVar[tuple[str, ...]] = ()

    @property
    @abstractmethod
    def scheme(self) -> str:
        """The URL scheme (``"hid"``, ``"serial"``, ``"loop"``, ...)."""

    @abstractmethod
    def __str__(self) -> str: ...

    @classmethod
    @abstractmethod
    def _from_parts(
        cls, text: str, scheme: str, raw_location: str, options: dict[str, str]
    ) -> DeviceUrl:
        """Build the URL from its parts; ``raw_location`` is still percent-encoded."""


def parse_device_url(text: str | DeviceUrl) -> DeviceUrl:
    """Parse a device URL into its dataclass.

    Parameters
    ----------
    text
        The URL, e.g. ``"hid://04d8:ef7e?serial=C"``. Surrounding whitespace is ignored.
        A :class:`DeviceUrl` is returned unchanged.

    Returns
    -------
    DeviceUrl
        A :class:`HidUrl`, :class:`UsbUrl`, :class:`SerialUrl`, :class:`VirtualUrl`,
        :class:`VolumeUrl` or :class:`FileUrl`.

    Raises
    ------
    InvalidUrlError
        The text is not ``scheme://...``, the scheme is unknown, an option is unknown or
        repeated, or a value is malformed (hex ids, baud rate, port numbers, ...).

    Examples
    --------
    >>> url = parse_device_url("hid://04D8:EF7E?serial=C")
    >>> url.vid, url.pid, url.serial
    (1240, 61310, 'C')
    >>> str(url)
    'hid://04d8:ef7e?serial=C'
    >>> parse_device_url("serial:///dev/ttyACM0?baud=115200").baudrate
    115200
    """
    if isinstance(text, DeviceUrl):
        return text
    if not isinstance(text, str):
        raise TypeError(f"a device URL is a str, not {type(text).__name__}")
    stripped = text.strip()
    match = _SCHEME_PATTERN.fullmatch(stripped)
    if match is None:
        raise InvalidUrlError(text, "expected scheme://..., e.g. hid://04d8:ef7e")
    scheme = match.group(1).lower()
    url_class = _CLASS_BY_SCHEME.get(scheme)
    if url_class is None:
        raise InvalidUrlError(
            text, f"unknown scheme '{scheme}' (known: {', '.join(sorted(SCHEMES))})"
        )
    location, separator, query = match.group(2).partition("?")
    options = _parse_query(text, query) if separator else {}
    unknown = sorted(set(options) - set(url_class.OPTIONS))
    if unknown:
        valid = ", ".join(url_class.OPTIONS) or "none"
        raise InvalidUrlError(
            text, f"unknown option {', '.join(map(repr, unknown))} for {scheme}:// (valid: {valid})"
        )
    return url_class._from_parts(text, scheme, location, options)


# -- URL classes -----------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class HidUrl(DeviceUrl):
    """A HID device: ``hid://VID:PID[?serial=S][&path=P][&backend=B]`` or ``hid:///dev/hidrawN``.

    Attributes
    ----------
    vid, pid : int | None
        USB vendor and product id (0..0xFFFF); None only when the device is given by path.
    serial : str | None
        The USB serial number string to match, or None for the first device.
    path : str | None
        A hidapi device path (``/dev/hidraw3``, libusb's ``1-2:1.0``); when set, the device is
        opened by path and vid/pid/serial are not used to find it.
    backend : str | None
        One of :data:`HID_BACKENDS`, or None for the platform default.
    """

    SCHEMES: ClassVar[tuple[str, ...]] = ("hid",)
    OPTIONS: ClassVar[tuple[str, ...]] = ("serial", "path", "backend")

    vid: int | None = None
    pid: int | None = None
    serial: str | None = None
    path: str | None = None
    backend: str | None = None

    def __post_init__(self) -> None:
        _check_ids(self, self.vid, self.pid, required=self.path is None)
        _check_nonempty(self, "serial", self.serial)
        _check_nonempty(self, "path", self.path)
        if self.backend is not None and self.backend not in HID_BACKENDS:
            raise InvalidUrlError(
                _describe(self),
                f"unknown HID backend '{self.backend}' (valid: {', '.join(HID_BACKENDS)})",
            )

    @property
    def scheme(self) -> str:
        """Always ``"hid"``."""
        return "hid"

    def __str__(self) -> str:
        if self.vid is None and self.path is not None and self.path.startswith("/"):
            text = "hid://" + _encode_path(self.path)
            return text + _format_query(serial=self.serial, backend=self.backend)
        location = _format_ids(self.vid, self.pid) if self.vid is not None else ""
        query = _format_query(serial=self.serial, path=self.path, backend=self.backend)
        return f"hid://{location}{query}"

    @classmethod
    def _from_parts(
        cls, text: str, scheme: str, raw_location: str, options: dict[str, str]
    ) -> HidUrl:
        location = _decode(text, raw_location)
        path = options.get("path")
        vid = pid = None
        if location.startswith("/"):
            if path is not None:
                raise InvalidUrlError(text, "a device path in the URL and a path= option")
            path = location
        elif location:
            vid, pid = _parse_ids(text, location)
        elif path is None:
            raise InvalidUrlError(
                text, "expected hid://VID:PID (hex, e.g. 04d8:ef7e) or hid:///dev/hidrawN"
            )
        return _construct(
            text, cls, vid=vid, pid=pid, serial=options.get("serial"), path=path,
            backend=options.get("backend"),
        )  # fmt: skip


@dataclass(frozen=True, slots=True)
class UsbUrl(DeviceUrl):
    """A raw USB device: ``usb://VID:PID[?serial=S][&interface=N][&bus=B][&address=A]``.

    Attributes
    ----------
    vid, pid : int
        USB vendor and product id (0..0xFFFF).
    serial : str | None
        The USB serial number string to match.
    interface : int | None
        bInterfaceNumber to claim (0..255); None picks the first HID-class interface.
    bus, address : int | None
        Bus number (0..255) and device address (1..127) to match, as ``lsusb`` prints them.
    """

    SCHEMES: ClassVar[tuple[str, ...]] = ("usb",)
    OPTIONS: ClassVar[tuple[str, ...]] = ("serial", "interface", "bus", "address")

    vid: int
    pid: int
    serial: str | None = None
    interface: int | None = None
    bus: int | None = None
    address: int | None = None

    def __post_init__(self) -> None:
        _check_ids(self, self.vid, self.pid, required=True)
        _check_nonempty(self, "serial", self.serial)
        _check_range(self, "interface", self.interface, 0, 255)
        _check_range(self, "bus", self.bus, 0, 255)
        _check_range(self, "address", self.address, 1, 127)

    @property
    def scheme(self) -> str:
        """Always ``"usb"``."""
        return "usb"

    def __str__(self) -> str:
        query = _format_query(
            serial=self.serial, interface=self.interface, bus=self.bus, address=self.address
        )
        return f"usb://{_format_ids(self.vid, self.pid)}{query}"

    @classmethod
    def _from_parts(
        cls, text: str, scheme: str, raw_location: str, options: dict[str, str]
    ) -> UsbUrl:
        location = _decode(text, raw_location)
        vid, pid = _parse_ids(text, location)
        return _construct(
            text,
            cls,
            vid=vid,
            pid=pid,
            serial=options.get("serial"),
            interface=_parse_optional_int(text, options, "interface"),
            bus=_parse_optional_int(text, options, "bus"),
            address=_parse_optional_int(text, options, "address"),
        )


@dataclass(frozen=True, slots=True)
class SerialUrl(DeviceUrl):
    """A serial port: ``serial:///dev/ttyACM0?baud=115200``, ``loop://``, ``socket://h:p``.

    Attributes
    ----------
    port : str
        What pyserial's ``serial_for_url`` opens: a device (``/dev/ttyACM0``, ``COM3``) or
        one of its URLs (``loop://``, ``socket://host:port``, ``rfc2217://host:port``).
    baudrate : int | None
        Baud rate (option ``baud``, a positive integer); None leaves pyserial's default.
    bytesize : int | None
        Data bits, 5..8.
    parity : str | None
        One of ``N E O M S``.
    stopbits : float | None
        1, 1.5 or 2.
    rtscts, xonxoff : bool | None
        Hardware and software flow control (``1/0``, ``true/false``, ``yes/no``, ``on/off``).
    """

    SCHEMES: ClassVar[tuple[str, ...]] = ("serial", "loop", "socket", "rfc2217")
    OPTIONS: ClassVar[tuple[str, ...]] = (
        "baud", "bytesize", "parity", "stopbits", "rtscts", "xonxoff",
    )  # fmt: skip

    port: str
    baudrate: int | None = None
    bytesize: int | None = None
    parity: str | None = None
    stopbits: float | None = None
    rtscts: bool | None = None
    xonxoff: bool | None = None

    def __post_init__(self) -> None:
        _check_nonempty(self, "port", self.port)
        if self.port is None:
            raise InvalidUrlError(_describe(self), "a serial URL needs a port")
        if self.baudrate is not None and (
            isinstance(self.baudrate, bool) or not isinstance(self.baudrate, int)
        ):
            raise InvalidUrlError(_describe(self), "baud must be an integer")
        _check_range(self, "baud", self.baudrate, 1, None)
        _check_range(self, "bytesize", self.bytesize, 5, 8)
        if self.parity is not None and self.parity not in _PARITIES:
            raise InvalidUrlError(_describe(self), f"parity must be one of {' '.join(_PARITIES)}")
        if self.stopbits is not None and self.stopbits not in _STOPBITS:
            raise InvalidUrlError(_describe(self), "stopbits must be 1, 1.5 or 2")
        scheme, separator, rest = self.port.partition("://")
        if separator and scheme not in ("loop", "socket", "rfc2217"):
            raise InvalidUrlError(
                _describe(self),
                f"pyserial URL '{scheme}://' is not supported (use loop://, socket://, "
                "rfc2217:// or a device path)",
            )
        if separator and scheme == "loop" and rest:
            raise InvalidUrlError(_describe(self), "loop:// takes no host or path")
        if separator and scheme != "loop":
            _parse_host_port(_describe(self), rest)

    @property
    def scheme(self) -> str:
        """``"serial"`` for a device path, else pyserial's scheme (``"loop"``, ...)."""
        scheme, separator, _ = self.port.partition("://")
        return scheme if separator else "serial"

    @property
    def is_pyserial_url(self) -> bool:
        """True for ``loop://``, ``socket://`` and ``rfc2217://``, False for a device path."""
        return "://" in self.port

    def __str__(self) -> str:
        query = _format_query(
            baud=self.baudrate,
            bytesize=self.bytesize,
            parity=self.parity,
            stopbits=_format_stopbits(self.stopbits),
            rtscts=self.rtscts,
            xonxoff=self.xonxoff,
        )
        if self.is_pyserial_url:
            scheme, _, rest = self.port.partition("://")
            return f"{scheme}://{_encode_path(rest)}{query}"
        return f"serial://{_encode_path(self.port)}{query}"

    @classmethod
    def _from_parts(
        cls, text: str, scheme: str, raw_location: str, options: dict[str, str]
    ) -> SerialUrl:
        location = _decode(text, raw_location)
        if scheme == "serial":
            if not location:
                raise InvalidUrlError(text, "expected serial:///dev/ttyXXX or serial://COMn")
            if "://" in location:
                raise InvalidUrlError(
                    text, "serial:// takes a device path; write loop:// or socket:// directly"
                )
            port = location
        else:
            port = f"{scheme}://{location}"
        return _construct(
            text,
            cls,
            port=port,
            baudrate=_parse_optional_int(text, options, "baud"),
            bytesize=_parse_optional_int(text, options, "bytesize"),
            parity=options["parity"].upper() if "parity" in options else None,
            stopbits=_parse_stopbits(text, options.get("stopbits")),
            rtscts=_parse_optional_bool(text, options, "rtscts"),
            xonxoff=_parse_optional_bool(text, options, "xonxoff"),
        )


@dataclass(frozen=True, slots=True)
class VirtualUrl(DeviceUrl):
    """An in-process channel: ``virtual://NAME`` (letters, digits, ``.``, ``_``, ``-``).

    See :mod:`lfd.transport.virtual` for how a device end is attached to the name.
    """

    SCHEMES: ClassVar[tuple[str, ...]] = ("virtual",)

    name: str

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _VIRTUAL_NAME_PATTERN.fullmatch(self.name):
            raise InvalidUrlError(
                _describe(self),
                "a virtual channel name is letters, digits, '.', '_' and '-' (e.g. panel-1)",
            )

    @property
    def scheme(self) -> str:
        """Always ``"virtual"``."""
        return "virtual"

    def __str__(self) -> str:
        return f"virtual://{self.name}"

    @classmethod
    def _from_parts(
        cls, text: str, scheme: str, raw_location: str, options: dict[str, str]
    ) -> VirtualUrl:
        return _construct(text, cls, name=_decode(text, raw_location))


@dataclass(frozen=True, slots=True)
class _PathUrl(DeviceUrl):
    """Shared by ``volume://`` and ``file://``: an absolute local path, no options."""

    path: str

    def __post_init__(self) -> None:
        if not isinstance(self.path, str) or not _is_absolute_path(self.path):
            raise InvalidUrlError(
                _describe(self), f"{self.scheme}:// needs an absolute path ({self.scheme}:///...)"
            )

    @property
    def scheme(self) -> str:
        """The URL scheme."""
        return self.SCHEMES[0]

    def __str__(self) -> str:
        if _WINDOWS_DRIVE_PATH.match(self.path):
            return f"{self.scheme}:///{_encode_path(self.path)}"
        encoded = _encode_path(self.path)
        if _DRIVE_IN_URL.match(encoded):
            # A POSIX path that looks like "/C:/...": escape the colon so it stays POSIX.
            encoded = encoded[:2] + "%3A" + encoded[3:]
        return f"{self.scheme}://{encoded}"

    @classmethod
    def _from_parts(
        cls, text: str, scheme: str, raw_location: str, options: dict[str, str]
    ) -> _PathUrl:
        # file:///C:/x -> "C:/x": the slash before a drive letter belongs to the URL. Checked
        # before decoding, so a POSIX path "/C:/x" can be written unambiguously as /C%3A/x.
        if _DRIVE_IN_URL.match(raw_location):
            raw_location = raw_location[1:]
        path = _decode(text, raw_location)
        if not _is_absolute_path(path):
            raise InvalidUrlError(text, f"{scheme}:// needs an absolute path ({scheme}:///...)")
        return _construct(text, cls, path=path)


@dataclass(frozen=True, slots=True)
class VolumeUrl(_PathUrl):
    """A mounted calibration drive: ``volume:///media/LKG`` (holds LKG_calibration/visual.json).

    Attributes
    ----------
    path : str
        The volume's mount point.
    """

    SCHEMES: ClassVar[tuple[str, ...]] = ("volume",)


@dataclass(frozen=True, slots=True)
class FileUrl(_PathUrl):
    """A calibration file: ``file:///path/to/visual.json``.

    Attributes
    ----------
    path : str
        The file's absolute path.
    """

    SCHEMES: ClassVar[tuple[str, ...]] = ("file",)


_URL_CLASSES: tuple[type[DeviceUrl], ...] = (
    HidUrl, UsbUrl, SerialUrl, VirtualUrl, VolumeUrl, FileUrl,
)  # fmt: skip
_CLASS_BY_SCHEME: dict[str, type[DeviceUrl]] = {
    scheme: url_class for url_class in _URL_CLASSES for scheme in url_class.SCHEMES
}
#: Every scheme :func:`parse_device_url` knows.
SCHEMES: frozenset[str] = frozenset(_CLASS_BY_SCHEME)


# -- helpers ---------------------------------------------------------------------------


def _describe(url: DeviceUrl) -> str:
    # The URL text for an error message; the object may be half-valid, so never fail here.
    try:
        return str(url)
    except Exception:
        return repr(url)


def _construct(text: str, url_class: type[Any], **fields: Any) -> Any:
    # Re-raise field validation errors against the text the user wrote, not our rendering.
    try:
        return url_class(**fields)
    except InvalidUrlError as error:
        raise InvalidUrlError(text, error.problem) from None


def _decode(text: str, value: str) -> str:
    try:
        return unquote(value, errors="strict")
    except UnicodeDecodeError:
        raise InvalidUrlError(text, "percent-escapes that are not UTF-8") from None


def _parse_query(text: str, query: str) -> dict[str, str]:
    options: dict[str, str] = {}
    if not query:
        return options
    for item in query.split("&"):
        key, separator, value = item.partition("=")
        key = _decode(text, key)
        if not key or not separator:
            raise InvalidUrlError(text, f"option {item!r} is not key=value")
        if key in options:
            raise InvalidUrlError(text, f"option '{key}' given twice")
        value = _decode(text, value)
        if not value:
            raise InvalidUrlError(text, f"option '{key}' has an empty value")
        options[key] = value
    return options


def _format_query(**options: object) -> str:
    parts = []
    for key, value in options.items():
        if value is None:
            continue
        if isinstance(value, bool):
            value = "true" if value else "false"
        parts.append(f"{key}={quote(str(value), safe='')}")
    return "?" + "&".join(parts) if parts else ""


def _encode_path(path: str) -> str:
    # Keep path separators and drive colons readable; escape what the parser splits on.
    return quote(path, safe="/:\\@!$'()*+,;=~[]")


def _parse_ids(text: str, location: str) -> tuple[int, int]:
    vid_text, separator, pid_text = location.partition(":")
    if not (
        separator and _HEX_ID_PATTERN.fullmatch(vid_text) and _HEX_ID_PATTERN.fullmatch(pid_text)
    ):
        raise InvalidUrlError(text, f"expected VID:PID as hex (e.g. 04d8:ef7e), got {location!r}")
    return int(vid_text, 16), int(pid_text, 16)


def _format_ids(vid: int | None, pid: int | None) -> str:
    return f"{vid:04x}:{pid:04x}"


def _check_ids(url: DeviceUrl, vid: int | None, pid: int | None, *, required: bool) -> None:
    if (vid is None) != (pid is None):
        raise InvalidUrlError(_describe(url), "give both vendor and product id, or neither")
    if vid is None:
        if required:
            raise InvalidUrlError(_describe(url), "a vendor and product id are required")
        return
    for name, value in (("vendor id", vid), ("product id", pid)):
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 0xFFFF:
            raise InvalidUrlError(_describe(url), f"{name} {value!r} is not in 0..0xFFFF")


def _check_range(url: DeviceUrl, name: str, value: int | None, low: int, high: int | None) -> None:
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, int):
        raise InvalidUrlError(_describe(url), f"{name} must be an integer")
    if value < low or (high is not None and value > high):
        bounds = f"{low}..{high}" if high is not None else f">= {low}"
        raise InvalidUrlError(_describe(url), f"{name} {value} is out of range ({bounds})")


def _check_nonempty(url: DeviceUrl, name: str, value: str | None) -> None:
    if value is not None and (not isinstance(value, str) or not value):
        raise InvalidUrlError(_describe(url), f"{name} must be a non-empty string")


def _parse_optional_int(text: str, options: Mapping[str, str], key: str) -> int | None:
    value = options.get(key)
    if value is None:
        return None
    # ASCII digits only: int() would also take "١٢" or "1_000", which str() cannot give back.
    if not _ASCII_INT_PATTERN.fullmatch(value) or (key == "baud" and int(value) == 0):
        kind = "a positive" if key == "baud" else "a non-negative"
        raise InvalidUrlError(text, f"option '{key}' must be {kind} integer, got {value!r}")
    return int(value)


def _parse_optional_bool(text: str, options: Mapping[str, str], key: str) -> bool | None:
    value = options.get(key)
    if value is None:
        return None
    word = value.lower()
    if word in _TRUE_WORDS:
        return True
    if word in _FALSE_WORDS:
        return False
    raise InvalidUrlError(text, f"option '{key}' must be true or false, got {value!r}")


def _parse_stopbits(text: str, value: str | None) -> float | None:
    if value is None:
        return None
    if value not in ("1", "1.5", "2"):
        raise InvalidUrlError(text, f"stopbits must be 1, 1.5 or 2, got {value!r}")
    return float(value)


def _format_stopbits(stopbits: float | None) -> str | None:
    if stopbits is None:
        return None
    return "1.5" if stopbits == 1.5 else str(int(stopbits))


def _parse_host_port(text: str, location: str) -> tuple[str, int]:
    match = _HOST_PORT_PATTERN.fullmatch(location)
    if match is None:
        raise InvalidUrlError(text, f"expected host:port, got {location!r}")
    port = int(match.group("port"))
    if not 1 <= port <= 65535:
        raise InvalidUrlError(text, f"TCP port {port} is out of range (1..65535)")
    return match.group("host"), port


def _is_absolute_path(path: str) -> bool:
    return path.startswith("/") or bool(_WINDOWS_DRIVE_PATH.match(path))
