"""conversion.tone: pre-compensation o = R⁻¹(T(i)) for a measured panel response."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conversion.tone import (
    apply_tone_response,
    apply_tone_response_reference,
    channel_response,
    compensation_curve,
    inverse_channel_response,
    target_eotf,
)
from lfd.errors import InputError
from lfd.profiles.model import ChannelTone, ToneResponse


def gammas(r: float, g: float, b: float) -> ToneResponse:
    return ToneResponse(
        red=ChannelTone(gamma=r), green=ChannelTone(gamma=g), blue=ChannelTone(gamma=b)
    )


def ramp_image(dtype: type = np.uint8) -> np.ndarray:
    top = np.iinfo(dtype).max
    values = np.linspace(0, top, 256).round().astype(dtype)
    return np.stack([values, values[::-1], values], axis=-1)[None].repeat(2, axis=0)


def test_panel_equal_to_target_is_identity() -> None:
    image = ramp_image()
    out = apply_tone_response(image, gammas(2.2, 2.2, 2.2), target="gamma:2.2")
    assert np.array_equal(out, image)
    assert out.dtype == np.uint8 and out.shape == image.shape


def test_linear_panel_gets_the_srgb_decoding() -> None:
    # R(o) = o: the code to send is the target light itself, T(i) = sRGB EOTF.
    image = ramp_image()
    out = apply_tone_response(image, gammas(1.0, 1.0, 1.0), target="srgb")
    i = image[0, :, 0] / 255.0
    expected = np.where(i <= 0.04045, i / 12.92, ((i + 0.055) / 1.055) ** 2.4)
    assert np.array_equal(out[0, :, 0], np.rint(expected * 255).astype(np.uint8))
    # sRGB(0.5) = 0.214041 (colour.models.eotf_sRGB, calibration-notes.md §5).
    assert target_eotf(np.array([0.5]))[0] == pytest.approx(0.214041, abs=1e-6)


def test_known_gamma_answer_and_channels_are_independent() -> None:
    image = np.full((1, 1, 3), 128, dtype=np.uint8)
    out = apply_tone_response(image, gammas(2.0, 2.4, 2.6), target="gamma:2.2")
    x = 128 / 255
    expected = [round(255 * x ** (2.2 / g)) for g in (2.0, 2.4, 2.6)]
    assert out[0, 0].tolist() == expected


def test_lut_of_a_gamma_matches_the_gamma_within_a_code() -> None:
    lut = tuple((np.linspace(0, 1, 256) ** 2.4).tolist())
    as_lut = ToneResponse(
        red=ChannelTone(lut=lut), green=ChannelTone(lut=lut), blue=ChannelTone(lut=lut)
    )
    image = ramp_image()
    a = apply_tone_response(image, as_lut).astype(int)
    b = apply_tone_response(image, gammas(2.4, 2.4, 2.4)).astype(int)
    assert np.abs(a - b).max() <= 1


def test_lut_inverse_round_trips_and_flat_runs_are_handled() -> None:
    channel = ChannelTone(lut=(0.0, 0.1, 0.1, 0.5, 1.0))
    codes = np.linspace(0, 1, 101)
    light = channel_response(channel, codes)
    back = channel_response(channel, inverse_channel_response(channel, light))
    assert np.allclose(back, light, atol=1e-9)
    assert np.all(np.diff(inverse_channel_response(channel, codes)) >= 0)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_table_lookup_equals_the_plain_reference(dtype: type) -> None:
    rng = np.random.default_rng(5)
    top = np.iinfo(dtype).max
    image = rng.integers(0, top + 1, (37, 53, 3), dtype=dtype)
    tone = ToneResponse(
        red=ChannelTone(gamma=2.31),
        green=ChannelTone(lut=tuple((np.linspace(0, 1, 17) ** 1.9).tolist())),
        blue=ChannelTone(gamma=1.8),
    )
    fast = apply_tone_response(image, tone)
    assert fast.dtype == dtype
    assert np.array_equal(fast, apply_tone_response_reference(image, tone))


@settings(max_examples=30, deadline=None)
@given(st.floats(0.5, 4.0), st.floats(0.5, 4.0))
def test_compensation_is_monotonic_and_keeps_black_and_white(panel: float, target: float) -> None:
    curve = compensation_curve(
        gammas(panel, panel, panel), np.linspace(0, 1, 257), target=f"gamma:{target}"
    )
    assert np.all(np.diff(curve, axis=0) >= -1e-12)
    assert np.allclose(curve[0], 0) and np.allclose(curve[-1], 1)
    # The panel shows the target light: R(o) = T(i).
    assert np.allclose(curve[:, 0] ** panel, np.linspace(0, 1, 257) ** target, atol=1e-9)


def test_none_returns_a_copy_and_bad_input_is_refused() -> None:
    image = ramp_image()
    copy = apply_tone_response(image, None)
    assert np.array_equal(copy, image) and copy is not image
    with pytest.raises(InputError, match=r"\(H, W, 3\) uint8 or uint16"):
        apply_tone_response(image.astype(np.float32), gammas(2.2, 2.2, 2.2))
    with pytest.raises(InputError, match=r"\(H, W, 3\)"):
        apply_tone_response(image[:, :, 0], gammas(2.2, 2.2, 2.2))
    with pytest.raises(InputError, match="unknown target curve"):
        apply_tone_response(image, gammas(2.2, 2.2, 2.2), target="rec709")
