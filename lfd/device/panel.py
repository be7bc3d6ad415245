"""Read one panel, whatever its URL, into a profile.

=====================================  =======================================  ==========
URL                                    how                                      protocol
=====================================  =======================================  ==========
``hid://``, ``usb://``                 Gen1 EEPROM pages over feature reports   ``looking-glass-gen1-hid``
``serial://``, ``socket://``, ...      LSP v1 READ_PARAMETERS                   ``lsp-v1``
``virtual://NAME``                     by what the attached device speaks       either
``volume://``, ``file://``             ``LKG_calibration/visual.json``          ``looking-glass-file``
=====================================  =======================================  ==========
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lfd.errors import ProfileError, ProtocolError
from lfd.profiles.looking_glass import profile_from_visual_json
from lfd.profiles.model import DisplayProfile, Provenance
from lfd.transport import open_transport, parse_device_url, read_calibration_file
from lfd.transport.base import SupportsFeatureReports
from lfd.transport.url import DeviceUrl

__all__ = ["PROTOCOLS", "PanelReading", "read_panel"]

PROTOCOLS = ("looking-glass-gen1-hid", "lsp-v1", "looking-glass-file")


@dataclass(frozen=True, slots=True)
class PanelReading:
    """What reading a panel gave.

    Attributes
    ----------
    url
        The panel's URL (opens it again).
    protocol
        One of :data:`PROTOCOLS`.
    profile
        The validated profile, provenance ``device``.
    device
        Extra facts from the device (firmware version, HID strings, ...).
    """

    url: str
    protocol: str
    profile: DisplayProfile
    device: dict[str, Any] = field(default_factory=dict)


def read_panel(url: str | DeviceUrl, *, reply_timeout: float | None = None) -> PanelReading:
    """Read a panel's calibration and identity.

    Raises
    ------
    InvalidUrlError, DeviceNotFoundError, LfdPermissionError, BackendUnavailableError
        The URL is bad, nothing is there, access is denied (the message has the udev fix),
        or the backend library is missing.
    LfdTimeoutError, DeviceDisconnectedError, ProtocolError
        The panel did not answer, went away, or answered garbage (for a Gen1 unit also: a
        value outside its model's plausible range, :mod:`lfd.device.plausible`).
    ProfileError
        The panel's calibration is not a valid profile (named field).
    """
    parsed = parse_device_url(url)
    address = str(parsed)
    if parsed.scheme in ("volume", "file"):
        data = read_calibration_file(parsed)
        provenance = Provenance(
            source="device", origin=address, method="LKG_calibration/visual.json"
        )
        profile = profile_from_visual_json(data, source=address, provenance=provenance)
        return PanelReading(address, "looking-glass-file", profile)
    with open_transport(parsed) as transport:
        if isinstance(transport, SupportsFeatureReports):
            from lfd.device.gen1 import read_gen1_calibration

            calibration = read_gen1_calibration(transport, **_timeout(reply_timeout))
            provenance = Provenance(source="device", origin=address, method="Gen1 HID EEPROM read")
            try:
                profile = profile_from_visual_json(
                    calibration, source=address, provenance=provenance
                )
            except ProfileError as error:
                raise ProfileError(
                    error.problem, field=error.field, source=f"{address} (calibration)"
                ) from None
            from lfd.device.plausible import check_plausible_calibration

            # The EEPROM has no checksum: a deterministic bit error passes the read checks.
            check_plausible_calibration(profile, source=address)
            return PanelReading(address, "looking-glass-gen1-hid", profile)
        from lfd.device.serial_panel import SerialPanelClient, profile_from_lens_parameters

        client = SerialPanelClient(transport, **_timeout(reply_timeout))
        identity = client.identify()
        readback = client.read_parameters()
        problems = readback.parameters.problems()
        if problems:
            raise ProtocolError(
                f"{address}: the panel's stored parameters are invalid: {problems[0]}"
            )
        profile = profile_from_lens_parameters(readback.parameters, identity, origin=address)
        device = {
            "vendor": identity.vendor,
            "model": identity.model,
            "firmware_version": ".".join(map(str, identity.firmware_version)),
            "protocol_version": identity.protocol_version,
            "active_bank": readback.bank,
        }
        return PanelReading(address, "lsp-v1", profile, device)


def _timeout(reply_timeout: float | None) -> dict[str, float]:
    return {} if reply_timeout is None else {"reply_timeout": reply_timeout}
