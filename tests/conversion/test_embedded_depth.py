"""Embedded phone depth (HEIF depth image, GDepth, Dynamic Depth) and guided refinement."""

from __future__ import annotations

import base64
import struct
from pathlib import Path

import cv2
import numpy as np
import pytest

from conversion.depth.embedded import (
    picture_with_embedded_depth,
    read_embedded_depth,
)
from conversion.depth.guided import guided_filter_reference, refine_depth
from lfd.errors import InputError

GDEPTH = "http://ns.google.com/photos/1.0/depthmap/"
GUID = b"0123456789ABCDEF0123456789ABCDEF"


def _app1(payload: bytes) -> bytes:
    return b"\xff\xe1" + struct.pack(">H", len(payload) + 2) + payload


def _jpeg(image: np.ndarray) -> bytes:
    ok, data = cv2.imencode(".jpg", image[:, :, ::-1])
    assert ok
    return data.tobytes()


def _with_segments(jpeg: bytes, segments: list[bytes]) -> bytes:
    return jpeg[:2] + b"".join(segments) + jpeg[2:]


def gdepth_jpeg(
    image: np.ndarray,
    codes: np.ndarray,
    *,
    form: str = "RangeInverse",
    near: float = 2.0,
    far: float = 10.0,
    chunk: int = 20000,
    drop_chunk: int | None = None,
    extended_xml: bytes | None = None,
) -> bytes:
    """A Lens Blur JPEG: GDepth fields in the standard XMP, the PNG in extended XMP chunks."""
    ok, png = cv2.imencode(".png", codes)
    assert ok
    standard = (
        b'<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF '
        b'xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#"><rdf:Description '
        b'xmlns:GDepth="' + GDEPTH.encode() + b'" xmlns:xmpNote="http://ns.adobe.com/xmp/note/" '
        b'GDepth:Format="' + form.encode() + b'" GDepth:Near="' + str(near).encode() + b'" '
        b'GDepth:Far="' + str(far).encode() + b'" GDepth:Mime="image/png" '
        b'xmpNote:HasExtendedXMP="' + GUID + b'"/></rdf:RDF></x:xmpmeta>'
    )
    extended = extended_xml or (
        b'<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF '
        b'xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#"><rdf:Description '
        b'xmlns:GDepth="'
        + GDEPTH.encode()
        + b'" GDepth:Data="'
        + base64.b64encode(png.tobytes())
        + b'"/></rdf:RDF></x:xmpmeta>'
    )
    segments = [_app1(b"http://ns.adobe.com/xap/1.0/\x00" + standard)]
    for index, offset in enumerate(range(0, len(extended), chunk)):
        if index == drop_chunk:
            continue
        body = extended[offset : offset + chunk]
        header = GUID + struct.pack(">II", len(extended), offset)
        segments.append(_app1(b"http://ns.adobe.com/xmp/extension/\x00" + header + body))
    return _with_segments(_jpeg(image), segments)


@pytest.fixture
def photo() -> np.ndarray:
    rng = np.random.default_rng(3)
    return rng.integers(0, 255, (90, 120, 3), dtype=np.uint8)


def test_gdepth_range_inverse_dark_is_near(tmp_path: Path, photo: np.ndarray) -> None:
    codes = np.tile(np.linspace(0, 255, 120).astype(np.uint8), (90, 1))
    (tmp_path / "g.jpg").write_bytes(gdepth_jpeg(photo, codes, near=2.0, far=10.0))
    depth = read_embedded_depth(tmp_path / "g.jpg")
    assert depth is not None and depth.kind == "inverse"
    assert "GDepth RangeInverse" in str(depth.source)
    # Code 0 is the near plane (1/d = 1/near), code 255 the far one (1/d = 1/far).
    assert depth.values[0, 0] == pytest.approx(1 / 2.0, rel=1e-5)
    assert depth.values[0, -1] == pytest.approx(1 / 10.0, rel=1e-5)
    middle = codes[0, 60] / 255.0
    assert depth.values[0, 60] == pytest.approx(1 / 2.0 - middle * (1 / 2.0 - 1 / 10.0), rel=1e-5)


def test_gdepth_range_linear_is_metric(tmp_path: Path, photo: np.ndarray) -> None:
    codes = np.full((90, 120), 51, np.uint8)
    codes[:, :10] = 0
    (tmp_path / "g.jpg").write_bytes(gdepth_jpeg(photo, codes, form="RangeLinear"))
    depth = read_embedded_depth(tmp_path / "g.jpg")
    assert depth is not None and depth.kind == "metric"
    assert depth.values[5, 50] == pytest.approx(2.0 + 0.2 * 8.0, rel=1e-5)
    assert depth.values[5, 5] == pytest.approx(2.0)


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("dropped chunk", "incomplete"),
        ("bad xml", "corrupt XMP"),
        ("doctype", "DOCTYPE"),
        ("bad png", "GDepth depth map"),
        ("near above far", "Near < Far"),
    ],
)
def test_gdepth_bad_input_is_one_line_error(
    tmp_path: Path, photo: np.ndarray, case: str, message: str
) -> None:
    codes = np.zeros((90, 120), np.uint8)
    options: dict[str, object] = {}
    if case == "dropped chunk":
        codes = np.random.default_rng(0).integers(0, 255, (90, 120), dtype=np.uint8)
        options = {"chunk": 4000, "drop_chunk": 1}
    elif case == "bad xml":
        options = {"extended_xml": b'<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF'}
    elif case == "doctype":
        options = {
            "extended_xml": b'<!DOCTYPE x [<!ENTITY a "aaaa">]><x:xmpmeta xmlns:x="adobe:ns:meta/">'
            b"&a;</x:xmpmeta>"
        }
    elif case == "bad png":
        bogus = base64.b64encode(b"\x89PNG\r\n\x1a\n" + b"\x00" * 40)
        options = {
            "extended_xml": b'<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF '
            b'xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#"><rdf:Description '
            b'xmlns:GDepth="' + GDEPTH.encode() + b'" GDepth:Data="' + bogus + b'"/>'
            b"</rdf:RDF></x:xmpmeta>"
        }
    else:
        options = {"near": 10.0, "far": 2.0}
    (tmp_path / "g.jpg").write_bytes(gdepth_jpeg(photo, codes, **options))  # type: ignore[arg-type]
    with pytest.raises(InputError, match=message) as error:
        read_embedded_depth(tmp_path / "g.jpg")
    assert "\n" not in str(error.value)


def test_plain_jpeg_has_no_embedded_depth(tmp_path: Path, photo: np.ndarray) -> None:
    (tmp_path / "p.jpg").write_bytes(_jpeg(photo))
    assert read_embedded_depth(tmp_path / "p.jpg") is None
    assert picture_with_embedded_depth(tmp_path / "p.jpg") == (None, None, [])


def test_dynamic_depth_container_item(tmp_path: Path, photo: np.ndarray) -> None:
    codes = np.full((45, 60), 255, np.uint8)
    codes[10:30, 20:40] = 0  # near square
    _, png = cv2.imencode(".png", codes)
    item = png.tobytes()
    xmp = (
        b'<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF '
        b'xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#"><rdf:Description '
        b'xmlns:Container="http://ns.google.com/photos/1.0/container/" '
        b'xmlns:Item="http://ns.google.com/photos/1.0/container/item/" '
        b'xmlns:DepthMap="http://ns.google.com/photos/dd/1.0/depthmap/" '
        b'DepthMap:Format="RangeInverse" DepthMap:Near="1.5" DepthMap:Far="9" '
        b'DepthMap:ItemURI="depth.png"><Container:Directory><rdf:Seq>'
        b'<rdf:li rdf:parseType="Resource"><Container:Item Item:Mime="image/jpeg"/></rdf:li>'
        b'<rdf:li rdf:parseType="Resource"><Container:Item Item:Mime="image/png" '
        b'Item:Length="' + str(len(item)).encode() + b'" Item:DataURI="depth.png"/></rdf:li>'
        b"</rdf:Seq></Container:Directory></rdf:Description></rdf:RDF></x:xmpmeta>"
    )
    data = _with_segments(_jpeg(photo), [_app1(b"http://ns.adobe.com/xap/1.0/\x00" + xmp)])
    (tmp_path / "dd.jpg").write_bytes(data + item)
    depth = read_embedded_depth(tmp_path / "dd.jpg")
    assert depth is not None and "Dynamic Depth" in str(depth.source)
    assert depth.values[20, 30] == pytest.approx(1 / 1.5, rel=1e-5)
    assert depth.values[0, 0] == pytest.approx(1 / 9.0, rel=1e-5)
    # Truncated: the appended item is cut short.
    (tmp_path / "cut.jpg").write_bytes(data + item[: len(item) // 2])
    with pytest.raises(InputError):
        read_embedded_depth(tmp_path / "cut.jpg")


def test_real_iphone_heic_depth(shared_data: Path) -> None:
    depth = read_embedded_depth(shared_data / "phone_depth" / "pug.heic")
    assert depth is not None and depth.kind == "inverse" and depth.shape == (576, 768)
    assert "disparity" in str(depth.source)
    # The depth representation info maps codes 0..255 onto d_min..d_max (1.498..4.383).
    assert float(np.nanmin(depth.values)) == pytest.approx(1.498, abs=0.01)
    assert float(np.nanmax(depth.values)) == pytest.approx(4.383, abs=0.01)


def test_heic_without_depth_falls_back_with_a_note(shared_data: Path) -> None:
    path = shared_data / "phone_depth" / "spatial_photo.heic"
    assert read_embedded_depth(path) is None
    picture, depth, notes = picture_with_embedded_depth(path)
    assert depth is None and picture is not None and picture.shape == (2560, 2560, 3)
    assert len(notes) == 1 and "no depth image" in notes[0]


def test_real_lens_blur_flowers_are_near(shared_data: Path) -> None:
    path = shared_data / "phone_depth" / "google_lens_blur_dahlias.jpg"
    picture, depth, notes = picture_with_embedded_depth(path)
    assert depth is not None and picture is not None and picture.shape[:2] == depth.shape
    assert "GDepth RangeInverse" in notes[0]
    raw = read_embedded_depth(path)
    assert raw is not None
    # README: the near flowers are dark in the stored PNG, i.e. large 1/d here; the
    # nearest tenth of the refined map must lie where the raw map is nearest.
    near = depth.values > np.nanpercentile(depth.values, 90)
    small = cv2.resize(raw.values, depth.shape[::-1], interpolation=cv2.INTER_AREA)
    assert np.median(small[near]) > np.percentile(small, 75)


def test_guided_fast_path_equals_reference_on_random_inputs() -> None:
    rng = np.random.default_rng(5)
    guide = rng.random((40, 50)).astype(np.float32)
    source = rng.random((40, 50)).astype(np.float32)
    reference = guided_filter_reference(guide, source, 3, 1e-3)
    grey = np.round(guide * 255).astype(np.uint8)
    fast = cv2.ximgproc.guidedFilter(grey, source, 3, 1e-3 * 255**2)
    assert (
        np.abs(fast - guided_filter_reference(grey.astype(np.float32) / 255, source, 3, 1e-3)).max()
        < 2e-3
    )
    assert reference.shape == source.shape


def disc_scene(
    height: int, width: int, bleed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A red disc on blue with noise, and its depth 8x smaller, bleeding ``bleed`` px past it.

    Returns ``(disc mask, photo, coarse depth, coarse depth upsampled plainly)``.
    """
    rng = np.random.default_rng(1)
    yy, xx = np.mgrid[:height, :width]
    disc = (yy - height // 2) ** 2 + (xx - round(width * 0.47)) ** 2 < (0.29 * height) ** 2
    photo = np.where(disc[..., None], [200, 60, 40], [40, 90, 200]) + rng.normal(
        0, 6, (height, width, 3)
    )
    photo = np.clip(photo, 0, 255).astype(np.uint8)
    kernel = np.ones((2 * bleed + 1, 2 * bleed + 1), np.uint8)
    bled = cv2.dilate(disc.astype(np.uint8), kernel).astype(np.float32)
    coarse = cv2.resize(bled, (width // 8, height // 8), interpolation=cv2.INTER_AREA)
    plain = cv2.resize(coarse, (width, height), interpolation=cv2.INTER_LINEAR)
    return disc, photo, coarse, plain


def test_refined_depth_edge_follows_the_photo_edge() -> None:
    height, width = 240, 320
    # The coarse depth bleeds 6 px past the object and is 8x smaller: like phone depth.
    disc, photo, coarse, plain = disc_scene(height, width, 6)
    refined = refine_depth(coarse, photo, shape=(height, width))
    wrong_plain = np.mean((plain > 0.5) != disc)
    wrong_refined = np.mean((refined > 0.5) != disc)
    assert wrong_refined < 0.25 * wrong_plain
    # And the edge is sharp: few values between the two depths.
    assert np.mean((refined > 0.1) & (refined < 0.9)) < 0.01


def test_refine_refuses_a_different_view() -> None:
    with pytest.raises(InputError, match="aspect"):
        refine_depth(np.zeros((10, 10), np.float32), np.zeros((10, 30, 3), np.uint8))


def test_iphone_portrait_jpeg_mpf_disparity(tmp_path: Path) -> None:
    import io

    from PIL import Image

    rng = np.random.default_rng(0)
    photo = Image.fromarray(rng.integers(0, 255, (60, 80, 3), dtype=np.uint8))
    codes = np.tile((np.arange(80) * 3).astype(np.uint8), (60, 1))
    buffer = io.BytesIO()
    photo.save(buffer, format="MPO", save_all=True, append_images=[Image.fromarray(codes)])
    data = buffer.getvalue()
    with Image.open(io.BytesIO(data)) as opened:
        second = opened._MpoImageFile__mpoffsets[1]  # type: ignore[attr-defined]
    # Without Apple's depth XMP the second image is not taken for depth.
    (tmp_path / "plain.jpg").write_bytes(data)
    assert read_embedded_depth(tmp_path / "plain.jpg") is None
    xmp = (
        b'http://ns.adobe.com/xap/1.0/\x00<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF '
        b'xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#"><rdf:Description '
        b'xmlns:apdi="http://ns.apple.com/pixeldatainfo/1.0/" '
        b'apdi:AuxiliaryImageType="urn:com:apple:photo:2018:aux:depthData"/></rdf:RDF>'
        b"</x:xmpmeta>"
    )
    tagged = data[: second + 2] + _app1(xmp) + data[second + 2 :]
    (tmp_path / "portrait.jpg").write_bytes(tagged)
    depth = read_embedded_depth(tmp_path / "portrait.jpg")
    assert depth is not None and "MPF disparity" in str(depth.source)
    assert depth.shape == (60, 80) and depth.kind == "inverse"
    # Larger code = nearer: the map increases left to right like the codes (JPEG-lossy).
    assert np.corrcoef(depth.values.ravel(), codes.ravel())[0, 1] > 0.99


def test_heic_written_here_rgba_no_depth(tmp_path: Path) -> None:
    import pillow_heif  # a dependency (pyproject): no skip

    yy, xx = np.mgrid[:64, :48]
    rgba = np.stack([yy * 4, xx * 5, 255 - yy * 4, np.full_like(yy, 255)], axis=2).astype(np.uint8)
    heif = pillow_heif.from_bytes(mode="RGBA", size=(48, 64), data=rgba.tobytes())
    heif.save(tmp_path / "a.heic", quality=95)
    picture, depth, notes = picture_with_embedded_depth(tmp_path / "a.heic")
    assert picture is not None and picture.shape == (64, 48, 3) and depth is None
    assert np.abs(picture.astype(int) - rgba[:, :, :3]).mean() < 4  # lossy HEVC, smooth ramps
    assert notes == ["a.heic carries no depth image: depth from the depth model"]
    # --no-embedded-depth: decoded, no note.
    assert picture_with_embedded_depth(tmp_path / "a.heic", use_depth=False)[2] == []


def test_broken_unrelated_xmp_is_ignored(tmp_path: Path, photo: np.ndarray) -> None:
    # An editor's XMP, cut short: not depth metadata, so no reason to refuse the photo.
    broken = b'http://ns.adobe.com/xap/1.0/\x00<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF'
    (tmp_path / "p.jpg").write_bytes(_with_segments(_jpeg(photo), [_app1(broken)]))
    assert read_embedded_depth(tmp_path / "p.jpg") is None


def test_refine_uses_eps_in_the_documented_units() -> None:
    # With three equal channels the colour guided filter is the grey one with eps / 3
    # (He et al. eq. 14 with Σ = v·11ᵀ), so refine_depth (OpenCV, colour guide, eps for a
    # guide in [0, 1]) must equal the plain reference on the grey guide.
    rng = np.random.default_rng(2)
    grey = cv2.GaussianBlur(rng.random((48, 64)).astype(np.float32), (0, 0), 1.0)
    grey = np.round(255 * (grey - grey.min()) / (grey.max() - grey.min())).astype(np.uint8)
    depth = rng.random((48, 64)).astype(np.float32)
    depth[0, 0], depth[0, 1] = 0.0, 1.0  # the range the function normalises by
    guide = np.repeat(grey[:, :, None], 3, axis=2)
    ours = refine_depth(depth, guide, shape=(48, 64), radius=3, eps=3e-3, snap=False)
    reference = guided_filter_reference(grey.astype(np.float32) / 255, depth, 3, 1e-3)
    assert np.abs(ours - np.clip(reference, 0, 1)).max() < 5e-3
