"""Depth that phone photos carry inside the file: read it, say which one was used.

Formats read (:func:`read_embedded_depth`):

- **HEIF/HEIC** (Apple Portrait): an auxiliary depth image (pillow-heif
  ``info["depth_images"]``) with its ISO/IEC 23002-3 depth representation info: the
  ``representation_type`` says what the 8-bit codes are (0 uniform inverse Z, 1 uniform
  disparity, 2 uniform Z, 3 non-uniform disparity) and ``d_min``/``d_max`` (or
  ``z_near``/``z_far``) their range. Codes map linearly onto that range.
- **Google Camera Lens Blur** (``GDepth`` in the XMP): the depth PNG/JPEG is base64 in
  ``GDepth:Data`` of the *extended* XMP (APP1 chunks ``http://ns.adobe.com/xmp/extension/``,
  joined by their offsets). ``RangeInverse``: the normalised code ``v`` in ``[0, 1]`` is
  ``(1/d − 1/far) / (1/near − 1/far)`` inverted, i.e. ``1/d = 1/near − v·(1/near − 1/far)``;
  ``RangeLinear``: ``d = near + v·(far − near)``. So ``v = 0`` is *near* (dark = near).
- **Android Dynamic Depth 1.0** (``GContainer`` directory in the XMP): media items
  appended after the primary JPEG, each with ``Item:Mime`` and ``Item:Length``; the depth
  item is the one the ``DepthMap:ItemURI`` names (or the one with ``Item:Semantic="Depth"``),
  with ``DepthMap:Format``/``Near``/``Far`` as for GDepth.
- **iPhone Portrait JPEG** (MPF): extra MPF images whose own XMP names Apple depth or
  disparity data (``apdi``/``depthData``; mattes and gain maps are skipped); larger code =
  nearer (disparity).

The XMP is read with a bounded parser: at most :data:`MAX_XMP_BYTES`, no DOCTYPE or
entity declarations (refused before parsing, so no entity expansion can happen).

Public API
----------
- :func:`read_embedded_depth` ``(path) -> DepthMap | None``
- :func:`read_heif_picture` ``(path) -> NDArray[uint8]``
- :func:`picture_with_embedded_depth` ``(path, *, use_depth=True) -> (picture, depth, notes)``
- :func:`is_heif` ``(data) -> bool``
- :data:`MAX_XMP_BYTES`

References
----------
ISO/IEC 23002-3 (depth representation information); Google, "Depth Map" XMP metadata
(``GDepth``, developers.google.com/depth); Android Dynamic Depth 1.0 specification
(``GContainer``, ``GDepth``/``DepthMap``); Adobe XMP specification part 3 §1.1.3.1
(extended XMP in JPEG); CIPA DC-007 (Multi-Picture Format).
"""

from __future__ import annotations

import base64
import binascii
import io
import os
import re
import struct
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from conversion.inputs import DepthMap, depth_from_array
from lfd.errors import BackendUnavailableError, InputError

__all__ = [
    "HEIF_EXTENSIONS",
    "MAX_XMP_BYTES",
    "is_heif",
    "open_heif",
    "picture_with_embedded_depth",
    "read_embedded_depth",
    "read_heif_picture",
]

#: Largest XMP packet (standard plus extended) read, bytes. A 12 MP depth PNG in base64
#: is a few MB; more is no depth map.
MAX_XMP_BYTES: int = 64 << 20

#: Extensions sniffed as HEIF when the bytes say so (``ftyp`` brand).
HEIF_EXTENSIONS: frozenset[str] = frozenset({".heic", ".heif", ".hif", ".avif"})

_XMP_STANDARD = b"http://ns.adobe.com/xap/1.0/\x00"
_XMP_EXTENSION = b"http://ns.adobe.com/xmp/extension/\x00"
_GDEPTH_NS = "http://ns.google.com/photos/1.0/depthmap/"
_CONTAINER_NS = "http://ns.google.com/photos/1.0/container/"
_ITEM_NS = "http://ns.google.com/photos/1.0/container/item/"
_DYNAMIC_DEPTH_NS = "http://ns.google.com/photos/dd/1.0/depthmap/"
_DYNAMIC_ITEM_NS = "http://ns.google.com/photos/dd/1.0/item/"
_HEIF_BRANDS = (b"heic", b"heix", b"hevc", b"heim", b"heis", b"mif1", b"msf1", b"avif")


def is_heif(data: bytes) -> bool:
    """Whether bytes start like an ISO base media HEIF/AVIF file (``ftyp`` + HEIF brand)."""
    return len(data) >= 12 and data[4:8] == b"ftyp" and data[8:12] in _HEIF_BRANDS


def _heif_module():  # type: ignore[no-untyped-def]
    try:
        import pillow_heif
    except ImportError as error:
        raise BackendUnavailableError(
            "heif", hint="pip install pillow-heif", reason=f"cannot read HEIF: {error}"
        ) from error
    return pillow_heif


def open_heif(data: bytes, path: str):  # type: ignore[no-untyped-def]
    """Open HEIF bytes with pillow-heif; a corrupt file is a one-line :class:`InputError`."""
    pillow_heif = _heif_module()
    try:
        return pillow_heif.open_heif(io.BytesIO(data), convert_hdr_to_8bit=True)
    except (ValueError, RuntimeError, OSError, SyntaxError) as error:
        reason = " ".join(str(error).split())[:120]
        raise InputError(f"not a readable HEIF file: {reason}", path=path) from None


def read_heif_picture(path: str | os.PathLike[str], index: int = 0) -> NDArray[np.uint8]:
    """Decode one top-level image of a HEIF/HEIC file as ``(H, W, 3)`` uint8 RGB.

    Raises
    ------
    InputError
        Not a HEIF file, a corrupt one, or no image ``index`` in it.
    BackendUnavailableError
        pillow-heif is not installed.
    """
    from conversion.inputs import to_rgb8
    from lfd.files import read_regular_file

    file = str(path)
    heif = open_heif(read_regular_file(Path(path)), file)
    if index >= len(heif):
        raise InputError(f"the HEIF file holds {len(heif)} image(s), not {index + 1}", path=file)
    from conversion.inputs import MAX_INPUT_PIXELS

    width, height = heif[index].size
    if width * height > MAX_INPUT_PIXELS:
        # Refused from the header: decoding would allocate the whole image first.
        raise InputError(
            f"the HEIF declares {width}x{height} ({width * height / 1e6:.0f} MP), over the "
            f"{MAX_INPUT_PIXELS / 1e6:.0f} MP limit: not decoded",
            path=file,
        )
    try:
        # RGB, RGBA (alpha composited over black by to_rgb8) or 16-bit: to_rgb8 handles them.
        array = np.asarray(heif[index])
    except (ValueError, RuntimeError, OSError) as error:
        reason = " ".join(str(error).split())[:120]
        raise InputError(f"HEIF image {index} cannot be decoded: {reason}", path=file) from None
    return to_rgb8(array, path=file)


def _heif_depth(data: bytes, path: str) -> DepthMap | None:
    heif = open_heif(data, path)
    images = heif.info.get("depth_images") or []
    if not images:
        return None
    depth_image = images[0]
    try:
        codes = np.asarray(depth_image)
    except (ValueError, RuntimeError, OSError) as error:
        reason = " ".join(str(error).split())[:120]
        raise InputError(
            f"the embedded depth image cannot be decoded: {reason}", path=path
        ) from None
    if codes.ndim == 3:
        codes = codes[:, :, 0]
    metadata = depth_image.info.get("metadata") or {}
    representation = metadata.get("representation_type")
    maximum = float(np.iinfo(codes.dtype).max) if codes.dtype.kind == "u" else 1.0
    unit = codes.astype(np.float32) / np.float32(maximum)
    width, height = codes.shape[1], codes.shape[0]
    if representation == 2:  # uniform Z: distance, larger = farther
        near = float(metadata.get("z_near", 1.0) or 1.0)
        far = float(metadata.get("z_far", near + 1.0) or near + 1.0)
        values = near + unit * (far - near)
        kind, what = "metric", f"depth (Z {near:.3g}..{far:.3g})"
    else:  # 0 inverse Z, 1 and 3 disparity: larger = nearer, a linear code of the range
        low = float(metadata.get("d_min", 0.0) or 0.0)
        high = float(metadata.get("d_max", 1.0) or 1.0)
        if not high > low:
            low, high = 0.0, 1.0
        values = low + unit * (high - low)
        name = {0: "inverse depth", 1: "disparity", 3: "non-uniform disparity"}
        kind = "inverse"
        what = f"{name.get(representation, 'disparity')} ({low:.3g}..{high:.3g})"
    source = f"embedded HEIF depth image, {what}, {width}x{height}"
    return depth_from_array(values, kind, source=source)


def _jpeg_segments(data: bytes) -> list[tuple[int, bytes]]:
    """The marker segments of a JPEG before its image data: ``(marker, payload)``."""
    if data[:2] != b"\xff\xd8":
        return []
    segments: list[tuple[int, bytes]] = []
    position = 2
    while position + 4 <= len(data):
        if data[position] != 0xFF:
            break
        marker = data[position + 1]
        if marker == 0xFF:  # fill byte
            position += 1
            continue
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
            position += 2
            continue
        if marker in (0xDA, 0xD9):  # start of scan / end: no more metadata segments
            break
        (length,) = struct.unpack(">H", data[position + 2 : position + 4])
        if length < 2 or position + 2 + length > len(data):
            break
        segments.append((marker, data[position + 4 : position + 2 + length]))
        position += 2 + length
    return segments


def _xmp_packets(data: bytes, path: str) -> tuple[bytes | None, bytes | None]:
    """The standard and the joined extended XMP of a JPEG (None where absent)."""
    standard: bytes | None = None
    chunks: dict[bytes, dict[int, bytes]] = {}
    totals: dict[bytes, int] = {}
    for marker, payload in _jpeg_segments(data):
        if marker != 0xE1:
            continue
        if payload.startswith(_XMP_STANDARD) and standard is None:
            standard = payload[len(_XMP_STANDARD) :]
        elif payload.startswith(_XMP_EXTENSION):
            body = payload[len(_XMP_EXTENSION) :]
            if len(body) < 40:
                raise InputError("an extended XMP chunk is truncated", path=path)
            guid = body[:32]
            total, offset = struct.unpack(">II", body[32:40])
            if total > MAX_XMP_BYTES:
                raise InputError(
                    f"extended XMP claims {total} bytes, over the {MAX_XMP_BYTES >> 20} MB limit",
                    path=path,
                )
            totals[guid] = total
            chunks.setdefault(guid, {})[offset] = body[40:]
    if standard is None:
        return None, None
    if not chunks:
        return standard, None
    wanted = re.search(rb'HasExtendedXMP\s*=\s*["\']([0-9A-Fa-f]{32})', standard)
    guid = wanted[1] if wanted and wanted[1] in chunks else next(iter(chunks))
    total = totals[guid]
    joined = bytearray()
    for offset in sorted(chunks[guid]):
        if offset != len(joined):
            raise InputError(
                f"extended XMP is incomplete (a chunk at {len(joined)} of {total} bytes is missing)",
                path=path,
            )
        joined += chunks[guid][offset]
    if len(joined) != total:
        raise InputError(f"extended XMP is truncated ({len(joined)} of {total} bytes)", path=path)
    return standard, bytes(joined)


def _parse_xmp(packet: bytes, path: str) -> ElementTree.Element:
    """Parse an XMP packet with no DTD and no entities (refused before parsing)."""
    if len(packet) > MAX_XMP_BYTES:
        raise InputError("XMP packet over the size limit", path=path)
    if b"<!DOCTYPE" in packet or b"<!ENTITY" in packet:
        raise InputError("XMP with a DOCTYPE or entity declarations is refused", path=path)
    start = packet.find(b"<x:xmpmeta")
    if start < 0:
        start = packet.find(b"<rdf:RDF")
    end_meta = packet.rfind(b"</x:xmpmeta>")
    if start < 0:
        raise InputError("corrupt XMP: no xmpmeta or RDF element", path=path)
    body = packet[start : end_meta + len(b"</x:xmpmeta>")] if end_meta > start else packet[start:]
    try:
        return ElementTree.fromstring(body)
    except ElementTree.ParseError as error:
        raise InputError(f"corrupt XMP: {error}", path=path) from None


def _properties(root: ElementTree.Element, namespace: str) -> dict[str, str]:
    """Every attribute and simple child element in ``namespace``, by local name (first wins)."""
    found: dict[str, str] = {}
    prefix = "{" + namespace + "}"
    for element in root.iter():
        for key, value in element.attrib.items():
            if key.startswith(prefix):
                found.setdefault(key[len(prefix) :], value)
        if element.tag.startswith(prefix) and element.text and element.text.strip():
            found.setdefault(element.tag[len(prefix) :], element.text.strip())
    return found


def _decode_depth_image(
    data: bytes, path: str, what: str
) -> NDArray[np.uint8] | NDArray[np.uint16]:
    """A PNG/JPEG depth image's codes (its first channel), ``(H, W)`` uint8 or uint16."""
    import cv2

    from conversion.imageio import MAX_DECODE_PIXELS, declared_image_size

    size = declared_image_size(data)
    if size is None or size[0] * size[1] > MAX_DECODE_PIXELS or min(size) < 1:
        raise InputError(f"the embedded {what} is not a readable PNG/JPEG", path=path)
    decoded = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if decoded is None or decoded.dtype not in (np.uint8, np.uint16):
        raise InputError(f"the embedded {what} is corrupt or truncated", path=path)
    if decoded.ndim == 3:
        decoded = decoded[:, :, 0]
    return decoded


def _unit_table(codes: NDArray[np.uint8] | NDArray[np.uint16]) -> NDArray[np.float32]:
    """``code / max`` for every possible code of the map's type, ``(256,)`` or ``(65536,)``.

    A map of codes becomes values by one table look-up, ``table[codes]``, instead of
    arithmetic on every pixel (a 1536x2048 GDepth map: 3 passes over 3 M floats saved).
    """
    maximum = np.iinfo(codes.dtype).max
    return np.arange(maximum + 1, dtype=np.float32) / np.float32(maximum)


def _range_depth(
    codes: NDArray[np.uint8] | NDArray[np.uint16], fields: dict[str, str], path: str, label: str
) -> DepthMap:
    """GDepth / Dynamic Depth range codes -> a DepthMap (``inverse`` 1/d or ``metric`` d)."""
    form = fields.get("Format", "RangeInverse")
    try:
        near, far = float(fields.get("Near", "nan")), float(fields.get("Far", "nan"))
    except ValueError:
        raise InputError(f"{label}: Near/Far are not numbers", path=path) from None
    if not (np.isfinite(near) and np.isfinite(far) and 0 < near < far):
        raise InputError(f"{label}: needs 0 < Near < Far, got {near!r}, {far!r}", path=path)
    height, width = codes.shape
    unit = _unit_table(codes)
    if form == "RangeInverse":
        table = 1.0 / near - unit * (1.0 / near - 1.0 / far)
        kind = "inverse"
    elif form == "RangeLinear":
        table = near + unit * (far - near)
        kind = "metric"
    else:
        raise InputError(f"{label}: unknown depth format {form!r}", path=path)
    source = f"embedded {label} {form} (near {near:.4g}, far {far:.4g}), {width}x{height}"
    values = table.astype(np.float32)[codes]
    # Finite and positive for every code (0 < near < far): no value is unknown.
    return DepthMap(values, kind, np.ones(codes.shape, np.bool_), source)


def _gdepth(fields: dict[str, str], path: str) -> DepthMap:
    try:
        payload = base64.b64decode(fields["Data"], validate=False)
    except (binascii.Error, ValueError):
        raise InputError("GDepth:Data is not valid base64", path=path) from None
    codes = _decode_depth_image(payload, path, "GDepth depth map")
    return _range_depth(codes, fields, path, "GDepth")


def _dynamic_depth(root: ElementTree.Element, data: bytes, path: str) -> DepthMap | None:
    items: list[dict[str, str]] = []
    item_prefixes = ("{" + _ITEM_NS + "}", "{" + _DYNAMIC_ITEM_NS + "}")
    for element in root.iter():
        fields = {
            key.split("}", 1)[1]: value
            for key, value in element.attrib.items()
            if key.startswith(item_prefixes)
        }
        if "Mime" in fields:
            items.append(fields)
    if len(items) < 2:
        return None
    depth_fields = _properties(root, _DYNAMIC_DEPTH_NS) or _properties(root, _GDEPTH_NS)
    uri = depth_fields.get("ItemURI")
    lengths: list[int] = []
    for item in items[1:]:
        try:
            lengths.append(int(item.get("Length", "-1")) + int(item.get("Padding", "0") or 0))
        except ValueError:
            raise InputError("GContainer: an item Length is not a number", path=path) from None
    if any(length < 0 for length in lengths) or sum(lengths) > len(data):
        raise InputError("GContainer items are longer than the file (truncated?)", path=path)
    position = len(data) - sum(lengths)
    for item, length in zip(items[1:], lengths, strict=True):
        chosen = item.get("DataURI") == uri if uri else item.get("Semantic") == "Depth"
        if chosen and item.get("Mime", "").startswith("image/"):
            codes = _decode_depth_image(data[position : position + length], path, "depth item")
            return _range_depth(codes, depth_fields, path, "Dynamic Depth")
        position += length
    return None


def _mpf_depth(data: bytes, path: str) -> DepthMap | None:
    """An iPhone Portrait JPEG's MPF auxiliary disparity image, if any."""
    if b"MPF\x00" not in data[: 1 << 20]:
        return None
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(io.BytesIO(data)) as picture:
            frames = int(getattr(picture, "n_frames", 1))
            offsets = getattr(picture, "_MpoImageFile__mpoffsets", None)
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError):
        return None
    if frames < 2 or not offsets:
        return None
    for index in range(1, frames):
        start = offsets[index]
        end = offsets[index + 1] if index + 1 < len(offsets) else len(data)
        frame = data[start:end]
        head = frame[: 1 << 16]
        if b"matte" in head.lower() or b"gainmap" in head.lower():
            continue
        if b"depthData" in head or b"apdi" in head or b"disparity" in head.lower():
            codes = _decode_depth_image(frame, path, "MPF disparity image")
            unit = _unit_table(codes)[codes]
            return depth_from_array(
                unit,
                "inverse",
                source=f"embedded MPF disparity image, {unit.shape[1]}x{unit.shape[0]}",
            )
    return None


def read_embedded_depth(path: str | os.PathLike[str]) -> DepthMap | None:
    """The depth a photo carries inside its file, or None when it carries none.

    Parameters
    ----------
    path
        A HEIF/HEIC or JPEG file.

    Returns
    -------
    DepthMap or None
        At the depth image's own size (usually smaller than the photo; upsample it with
        :func:`conversion.depth.guided.refine_depth`). ``kind`` is ``"inverse"`` (larger
        = nearer: disparity, 1/d) or ``"metric"``; ``source`` names the embedded format,
        its range and size, for the user's note.

    Raises
    ------
    InputError
        The file claims depth but it is unusable: a corrupt XMP, truncated extended XMP,
        a depth image that does not decode, nonsensical near/far.
    BackendUnavailableError
        A HEIF file and no pillow-heif.
    """
    from lfd.files import read_regular_file

    file = str(path)
    data = read_regular_file(Path(path))
    if is_heif(data):
        return _heif_depth(data, file)
    standard, extended = _xmp_packets(data, file)
    # Only XMP that speaks of Google depth is parsed: an ordinary photo's XMP (editors,
    # cameras), even a broken one, must not stop a conversion that never needed it.
    if standard is not None and b"ns.google.com/photos" in standard:
        root = _parse_xmp(standard, file)
        fields = _properties(root, _GDEPTH_NS)
        if extended is not None:
            # Format/Near/Far sit in the standard packet, Data in the extended one.
            fields = {**_properties(_parse_xmp(extended, file), _GDEPTH_NS), **fields}
        if "Data" in fields:
            return _gdepth(fields, file)
        dynamic = _dynamic_depth(root, data, file)
        if dynamic is not None:
            return dynamic
        if "Format" in fields:
            raise InputError(
                "GDepth metadata names a depth map but the extended XMP holding it is missing",
                path=file,
            )
    return _mpf_depth(data, file)


def _may_carry_depth(path: Path) -> bool:
    """Whether a JPEG names depth data (Google XMP, Apple depth) anywhere: a quick scan.

    Only then is the photo decoded at once, beside the depth reader; a photo without
    such names is left to the caller's ordinary reader (no decode is wasted).
    """
    from lfd.files import read_regular_file

    try:
        data = read_regular_file(path)
    except (InputError, OSError):
        return False
    return b"ns.google.com/photos" in data or b"depthData" in data or b"apdi" in data


def _decode_for_refinement(path: Path) -> NDArray[np.uint8]:
    """A JPEG decoded at a reduced scale (libjpeg's DCT scaling: 1/2, 1/4, 1/8) no smaller
    than the refinement's working size and resized to it, ``(h, w, 3)`` uint8 RGB (in
    full, unresized, where no reduction fits).

    Decoding a 12 MP photo at 1/2 costs about a third of the full decode, and the pixels
    dropped are the ones the working size (:func:`conversion.depth.guided.working_shape`)
    would average away. Orientation is ignored as :func:`conversion.inputs.load_picture`
    ignores it, so photo and depth stay aligned.
    """
    import cv2

    from conversion.depth.guided import MAX_REFINE_SIDE, working_shape
    from conversion.imageio import MAX_DECODE_PIXELS, declared_image_size
    from conversion.inputs import load_picture
    from lfd.files import read_regular_file

    data = read_regular_file(path)
    size = declared_image_size(data)
    if size is None or not 0 < size[0] * size[1] <= MAX_DECODE_PIXELS:
        return load_picture(path)  # which says what is wrong, in one line
    longest = max(size)
    flags = {8: cv2.IMREAD_REDUCED_COLOR_8, 4: cv2.IMREAD_REDUCED_COLOR_4,
             2: cv2.IMREAD_REDUCED_COLOR_2}  # fmt: skip
    factor = next((f for f in flags if longest / f >= MAX_REFINE_SIDE), None)
    if factor is None:
        return load_picture(path)
    decoded = cv2.imdecode(np.frombuffer(data, np.uint8),
                           flags[factor] | cv2.IMREAD_IGNORE_ORIENTATION)  # fmt: skip
    if decoded is None or decoded.ndim != 3:
        return load_picture(path)
    height, width = working_shape(size[1], size[0])
    small = cv2.resize(decoded, (width, height), interpolation=cv2.INTER_AREA)
    return cv2.cvtColor(small, cv2.COLOR_BGR2RGB)


def picture_with_embedded_depth(
    path: str | os.PathLike[str], *, use_depth: bool = True
) -> tuple[NDArray[np.uint8] | None, DepthMap | None, list[str]]:
    """A photo and its embedded depth, refined onto the photo's edges, for the converter.

    Parameters
    ----------
    path
        Any picture file. Only HEIF and JPEG files are looked into.
    use_depth
        False (``--no-embedded-depth``): ignore embedded depth; a HEIF is still decoded.

    Returns
    -------
    tuple
        ``(picture, depth, notes)``: ``picture`` is the decoded ``(H, W, 3)`` photo when
        this function had to decode it (HEIF, or a photo whose depth was refined: then
        at the working size of :func:`conversion.depth.guided.working_shape`), else
        None (the caller reads the file as usual); ``depth`` an ``inverse``
        :class:`DepthMap` at the picture's size (guided by its colour,
        :func:`conversion.depth.guided.refine_depth`) or None; ``notes`` say which
        embedded depth was used or that a HEIF had none.

    Raises
    ------
    InputError
        As :func:`read_embedded_depth` (corrupt XMP, truncated depth).
    """
    from conversion.depth.guided import refine_depth, working_shape
    from conversion.inputs import load_picture

    file = Path(path)
    try:
        with open(file, "rb") as handle:
            head = handle.read(16)
    except OSError:
        # Missing or unreadable: the ordinary picture reader says so in the project's words.
        return None, None, []
    heif = is_heif(head)
    if not heif and head[:2] != b"\xff\xd8":
        return None, None, []
    eye = [] if heif else _second_eye_note(file)
    if not use_depth:
        return (read_heif_picture(file) if heif else None), None, eye
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=1) as pool:
        # The depth is read (XMP parsed, its image decoded) while the photo decodes: the
        # decoders release the GIL, so on 2 cores the depth costs little beyond the photo.
        pending = pool.submit(read_embedded_depth, file)
        picture: NDArray[np.uint8] | None = None
        if heif:
            picture = read_heif_picture(file)
        elif _may_carry_depth(file):
            picture = _decode_for_refinement(file)
        try:
            depth = pending.result()
        except InputError as error:
            # The photo itself may be fine: say how to go on without its depth.
            problem = getattr(error, "problem", None) or str(error)
            raise InputError(
                f"{problem} (--no-embedded-depth ignores it)", path=str(file)
            ) from None
    if depth is None:
        note = f"{file.name} carries no depth image: depth from the depth model" if heif else ""
        return (picture if heif else None), None, ([note] if note else []) + eye
    if picture is None:
        picture = load_picture(file)
    values = depth.values if depth.kind != "metric" else 1.0 / depth.values
    height, width = working_shape(*picture.shape[:2])
    if picture.shape[:2] != (height, width):
        import cv2

        # The converter renders tiles far smaller than a 12 MP photo: resize the photo
        # once to the working size, refine there, and hand both on at that size.
        picture = cv2.resize(picture, (width, height), interpolation=cv2.INTER_AREA)
    refined = refine_depth(values, picture, shape=(height, width))
    notes = [f"depth: {depth.source}, upsampled to {width}x{height} guided by the photo's edges"]
    return picture, depth_from_array(refined, "inverse", source=depth.source), notes + eye


def _second_eye_note(file: Path) -> list[str]:
    """One note when a JPEG is a stereo MPO converted as a single picture (its first eye).

    Not used by default: a stereo conversion is another method (rectification check,
    disparity matching, refusals for too little overlap or swapped eyes) that the user
    picks with ``--stereo pair``; the note says it exists.
    """
    from conversion.stereo.pairs import mpo_carries_second_eye
    from lfd.files import read_regular_file

    try:
        data = read_regular_file(file)
    except (OSError, ValueError):
        return []  # the picture reader says what is wrong with the file
    if not mpo_carries_second_eye(data):
        return []
    return [f"{file.name} carries a second eye (a stereo MPO): its first image is converted "
            "alone; --stereo pair uses both"]  # fmt: skip
