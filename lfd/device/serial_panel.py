"""The host side of LSP v1, the serial protocol for lenticular panels with a microcontroller.

Spec: ``firmware_protocols/specs/lenticular_serial.md``. The codec is pure
(:mod:`firmware_protocols.lenticular_serial`); this client adds sequence numbers,
timeouts, bounded retries and the safe parameter install (write the inactive bank, read it
back, compare, commit by CRC-32), so a cut cable never leaves the panel without a valid
calibration.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import firmware_protocols.errors as codec
from firmware_protocols.lenticular_serial import (
    TRANSIENT_STATUSES,
    BankSelector,
    CommitResult,
    DeviceIdentity,
    DeviceState,
    Frame,
    FrameDecoder,
    LensParameters,
    ParametersReadback,
    Status,
    SubpixelCell,
    crc32,
    decode_commit_reply,
    decode_identify_reply,
    decode_read_parameters_reply,
    decode_status_reply,
    decode_write_parameters_reply,
    encode_commit_request,
    encode_identify_request,
    encode_parameters,
    encode_read_parameters_request,
    encode_status_request,
    encode_write_parameters_request,
)
from lfd.device.errors import translate_protocol_errors
from lfd.errors import LfdTimeoutError, ProtocolError
from lfd.profiles.looking_glass import profile_from_visual_json
from lfd.profiles.model import DisplayProfile, Provenance
from lfd.transport.base import Timeout, Transport

__all__ = [
    "SerialPanelClient",
    "lens_parameters_from_profile",
    "profile_from_lens_parameters",
]

Reply = TypeVar("Reply")


class SerialPanelClient:
    """Talk LSP v1 to a panel over an open byte transport (``serial://``, ``socket://``, ...).

    Parameters
    ----------
    transport
        An open transport.
    reply_timeout
        Seconds to wait for one reply, s.
    attempts
        Requests per command before giving up (timeouts and transient statuses such as
        BUSY are retried; other errors are not).
    """

    def __init__(
        self, transport: Transport, *, reply_timeout: float = 0.5, attempts: int = 3
    ) -> None:
        self.transport = transport
        self.reply_timeout = reply_timeout
        self.attempts = attempts
        self._decoder = FrameDecoder()
        self._sequence = 0

    # -- commands ----------------------------------------------------------------------

    def identify(self) -> DeviceIdentity:
        """IDENTIFY: vendor, model, serial, firmware and protocol versions."""
        return self._transact(encode_identify_request, decode_identify_reply)

    def status(self) -> DeviceState:
        """STATUS: active bank, validity, staged flag, commit count, last error."""
        return self._transact(encode_status_request, decode_status_reply)

    def read_parameters(self, bank: BankSelector = BankSelector.ACTIVE) -> ParametersReadback:
        """READ_PARAMETERS of the active (default) or inactive bank."""
        return self._transact(
            lambda seq: encode_read_parameters_request(seq, bank), decode_read_parameters_reply
        )

    def install_parameters(self, parameters: LensParameters) -> CommitResult:
        """Write parameters safely: inactive bank, read back, compare, commit by CRC-32.

        Until the commit succeeds the panel keeps using (and reporting) its old bank.

        Raises
        ------
        ProtocolError
            The read-back differs from what was written (nothing is committed).
        DeviceStatusError, LfdTimeoutError, DeviceDisconnectedError
            The panel refused, stopped answering or went away; its old bank stays active.
        """
        block = encode_parameters(parameters)
        written = self._transact(
            lambda seq: encode_write_parameters_request(seq, parameters),
            decode_write_parameters_reply,
        )
        if written.crc32 != crc32(block):
            raise ProtocolError(
                f"{self.transport.address}: the panel stored a different block (CRC 0x{written.crc32:08x}, "
                f"sent 0x{crc32(block):08x}); nothing committed",
                raw=block,
            )
        readback = self.read_parameters(BankSelector.INACTIVE)
        if readback.block != block:
            raise ProtocolError(
                f"{self.transport.address}: read-back of the inactive bank differs from what was written; "
                "nothing committed",
                raw=readback.block,
            )
        commits_before = self.status().commit_count
        try:
            return self._transact(
                lambda seq: encode_commit_request(seq, crc32(readback.block)), decode_commit_reply
            )
        except Exception as error:
            # COMMIT is not idempotent: if its reply was lost, a resend finds nothing staged.
            # STATUS tells whether the first one took effect (spec §COMMIT).
            code = getattr(error, "code", None)
            state = self.status()
            if (
                code == Status.NOT_STAGED
                and state.commit_count == (commits_before + 1) & 0xFFFFFFFF
            ):
                return CommitResult(state.active_bank, state.commit_count)
            raise

    # -- plumbing ----------------------------------------------------------------------

    def _transact(self, encode: Callable[[int], bytes], decode: Callable[..., Reply]) -> Reply:
        address = self.transport.address
        last: Exception | None = None
        with translate_protocol_errors(address, reply_timeout=self.reply_timeout):
            for _ in range(self.attempts):
                self._sequence = (self._sequence + 1) & 0xFF
                self.transport.write(encode(self._sequence))
                try:
                    return self._await(self._sequence, decode)
                except codec.DeviceStatusError as error:
                    if error.code not in TRANSIENT_STATUSES:
                        raise
                    last = error
                except TimeoutError as error:
                    last = error
        raise LfdTimeoutError(
            f"{address}: no valid reply in {self.attempts} attempts ({last})",
            address=address,
            timeout=self.reply_timeout,
        )

    def _await(self, sequence: int, decode: Callable[..., Reply]) -> Reply:
        deadline = Timeout(self.reply_timeout)
        while not deadline.expired():
            chunk = self.transport.read(1024, deadline.time_left())
            if not chunk:
                break
            for item in self._decoder.feed(chunk):
                if not isinstance(item, Frame):
                    continue  # line noise or a damaged frame: the decoder resynchronised
                try:
                    return decode(item, sequence=sequence)
                except codec.EchoError:
                    continue  # a late reply to an earlier request
        raise TimeoutError("no reply")


def profile_from_lens_parameters(
    parameters: LensParameters, identity: DeviceIdentity, *, origin: str
) -> DisplayProfile:
    """The profile a serial panel reports (via the visual.json mapping, so units and checks match)."""
    visual = {
        "configVersion": "3.0" if parameters.subpixel_cells else "1.0",
        "serial": identity.serial,
        "pitch": parameters.pitch,
        "slope": parameters.slope,
        "center": parameters.center,
        "fringe": parameters.fringe,
        "viewCone": parameters.view_cone,
        "invView": float(parameters.inv_view),
        "verticalAngle": parameters.vertical_angle,
        "DPI": parameters.dpi,
        "screenW": float(parameters.screen_width),
        "screenH": float(parameters.screen_height),
        "flipImageX": float(parameters.flip_x),
        "flipImageY": float(parameters.flip_y),
        "flipSubp": float(parameters.flip_subpixels),
        "CellPatternMode": float(parameters.cell_pattern_mode),
        "subpixelCells": [
            {
                "ROffsetX": c.r_x,
                "ROffsetY": c.r_y,
                "GOffsetX": c.g_x,
                "GOffsetY": c.g_y,
                "BOffsetX": c.b_x,
                "BOffsetY": c.b_y,
            }
            for c in parameters.subpixel_cells
        ],
    }
    major, minor, patch = identity.firmware_version
    provenance = Provenance(
        source="device",
        origin=origin,
        method=f"LSP v{identity.protocol_version} READ_PARAMETERS (firmware {major}.{minor}.{patch})",
    )
    profile = profile_from_visual_json(visual, source=origin, provenance=provenance)
    vendor = identity.vendor.strip() or profile.identity.vendor
    model = (
        profile.identity.model
        if profile.identity.model != "looking-glass-unknown"
        else identity.model or "unknown"
    )
    return profile.model_copy(
        update={
            "identity": profile.identity.model_copy(update={"vendor": vendor, "model": model}),
            "extensions": {},
        }
    )


def lens_parameters_from_profile(profile: DisplayProfile) -> LensParameters:
    """The LSP parameter block for a profile (what ``install_parameters`` writes)."""
    panel, lens = profile.panel, profile.lens
    return LensParameters(
        pitch=lens.pitch,
        slope=lens.slope,
        center=lens.center,
        dpi=panel.dpi,
        screen_width=panel.width,
        screen_height=panel.height,
        view_cone=profile.viewing.view_cone,
        inv_view=lens.inv_view,
        flip_x=lens.flip_image_x,
        flip_y=lens.flip_image_y,
        flip_subpixels=panel.subpixel_order == "BGR",
        cell_pattern_mode=panel.cell_pattern_mode,
        fringe=lens.fringe,
        vertical_angle=lens.vertical_angle,
        subpixel_cells=tuple(
            SubpixelCell(
                c.r_offset_x, c.r_offset_y, c.g_offset_x, c.g_offset_y, c.b_offset_x, c.b_offset_y
            )
            for c in panel.subpixel_cells
        ),
    )
