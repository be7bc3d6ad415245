"""A typographic 3D title card: text layers at chosen depths over a background.

What signage needs from ``lfd convert --text "..."`` without any model weights: the
words float in front of a background, each line on its own depth layer, with an
outline (legible over any background) and a soft drop shadow cast onto the background
plane. The card is a picture and an exact depth map (inverse depth, 1 = near), so the
converter renders it like any RGB-D input.

Layout: the text is word-wrapped (explicit newlines kept) at the largest font size
whose block fits inside the card's margins; a text that does not fit even at the
smallest legible size (1/40 of the card's height) is an :class:`~lfd.errors.InputError`.

Fonts come with the installed packages, never the network: DejaVu Sans Bold shipped in
matplotlib's ``mpl-data/fonts/ttf`` when matplotlib is installed, else Pillow's own
default font (``ImageFont.load_default(size)``, Pillow ≥ 10.1).

Public API
----------
- :class:`TextCard`
- :func:`text_card` ``(text, *, width=1536, height=2048, background=None, ...) -> TextCard``
- :func:`default_font_path` ``() -> Path | None``
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError

__all__ = ["MAX_TEXT_CHARS", "TextCard", "default_font_path", "text_card"]

#: Longest text accepted before any layout is tried (a title card, not a page).
MAX_TEXT_CHARS = 400

#: The smallest font size, as a fraction of the card's height (legible on a panel).
MIN_FONT_FRACTION = 1 / 40


@dataclass(frozen=True, slots=True)
class TextCard:
    """A rendered title card.

    Attributes
    ----------
    image
        ``(H, W, 3)`` uint8.
    depth
        ``(H, W)`` float32 inverse depth in ``[0, 1]``, 1 = near: background 0, each
        line at its layer's depth (outline included); the shadow stays on the background.
    lines
        The text as laid out, one entry per line.
    font_size
        Pixels.
    """

    image: NDArray[np.uint8]
    depth: NDArray[np.float32]
    lines: tuple[str, ...]
    font_size: int


def default_font_path() -> Path | None:
    """DejaVu Sans Bold from matplotlib's data folder, or None (found without importing it)."""
    spec = importlib.util.find_spec("matplotlib")
    if spec is None or spec.origin is None:
        return None
    path = Path(spec.origin).parent / "mpl-data" / "fonts" / "ttf" / "DejaVuSans-Bold.ttf"
    return path if path.is_file() else None


def _font(path: Path | None, size: int) -> Any:
    from PIL import ImageFont

    if path is None:
        return ImageFont.load_default(size=size)
    try:
        return ImageFont.truetype(str(path), size=size)
    except OSError as error:
        raise InputError(f"cannot read font: {error}", path=str(path)) from None


def _wrap(words_by_line: list[list[str]], font: Any, max_width: float) -> list[str] | None:
    """Greedy word wrap; None when a single word is wider than ``max_width``."""
    lines: list[str] = []
    for words in words_by_line:
        current = ""
        for word in words:
            trial = f"{current} {word}" if current else word
            if font.getlength(trial) <= max_width:
                current = trial
                continue
            if not current or font.getlength(word) > max_width:
                return None
            lines.append(current)
            current = word
        lines.append(current)
    return lines


def _gradient(height: int, width: int, top: tuple[int, int, int], bottom: tuple[int, int, int]):
    t = np.linspace(0.0, 1.0, height, dtype=np.float32)[:, None, None]
    colours = (1 - t) * np.asarray(top, np.float32) + t * np.asarray(bottom, np.float32)
    return np.broadcast_to(np.rint(colours), (height, width, 3)).astype(np.uint8)


def _cover(image: NDArray[np.uint8], height: int, width: int) -> NDArray[np.uint8]:
    """Scale and centre-crop a background picture to the card (no distortion)."""
    import cv2

    h, w = image.shape[:2]
    scale = max(height / h, width / w)
    size = (max(width, round(w * scale)), max(height, round(h * scale)))
    resized = cv2.resize(
        image, size, interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_CUBIC
    )
    y0, x0 = (size[1] - height) // 2, (size[0] - width) // 2
    return np.ascontiguousarray(resized[y0 : y0 + height, x0 : x0 + width, :3])


def text_card(
    text: str,
    *,
    width: int = 1536,
    height: int = 2048,
    background: NDArray[np.uint8] | None = None,
    gradient: tuple[tuple[int, int, int], tuple[int, int, int]] = ((18, 24, 64), (96, 28, 88)),
    colour: tuple[int, int, int] = (255, 244, 214),
    outline_colour: tuple[int, int, int] = (20, 16, 24),
    layer_depths: tuple[float, float] = (1.0, 0.55),
    margin: float = 0.08,
    font_path: str | Path | None = None,
) -> TextCard:
    """Lay a text out as a 3D title card.

    Parameters
    ----------
    text
        The words; newlines start new lines. Leading/trailing space is dropped.
    width, height
        Card size, pixels (make it the display's view aspect so nothing is cropped).
    background
        ``(h, w, 3)`` uint8 picture behind the text (scaled to cover the card), or None
        for a vertical gradient ``gradient = (top, bottom)`` (RGB).
    colour, outline_colour
        RGB of the letters and of their outline (``≈ font_size/14`` px wide).
    layer_depths
        Inverse depth ``(first line, last line)`` in ``(0, 1]``; the lines in between
        are spaced evenly, so a title stands in front of its subtitle. The background
        is at 0.
    margin
        Fraction of each side kept free of text.
    font_path
        A TrueType/OpenType font; None: :func:`default_font_path`, else Pillow's default.

    Returns
    -------
    TextCard

    Raises
    ------
    InputError
        Empty text, a text over :data:`MAX_TEXT_CHARS` characters or one that does not fit
        the card at the smallest size (one line each), bad sizes or depths, a bad font.
    """
    from PIL import Image, ImageDraw, ImageFilter

    clean = "".join(ch for ch in text if ch == "\n" or ch.isprintable()).strip()
    if not clean:
        raise InputError("--text is empty (give the words to show)")
    if len(clean) > MAX_TEXT_CHARS:
        raise InputError(
            f"text too long for a title card: {len(clean)} characters (at most {MAX_TEXT_CHARS})"
        )
    if not (16 <= width <= 8192 and 16 <= height <= 8192):
        raise InputError(f"card size {width}x{height} is outside 16..8192 pixels")
    if not all(0.0 < d <= 1.0 for d in layer_depths):
        raise InputError(f"layer depths {layer_depths} must be in (0, 1]")
    path = Path(font_path) if font_path is not None else default_font_path()
    words_by_line = [line.split() for line in clean.split("\n")]
    box_w, box_h = width * (1 - 2 * margin), height * (1 - 2 * margin)
    smallest = max(8, round(height * MIN_FONT_FRACTION))
    size = max(smallest, round(min(height / 6, width / 5)))
    lines: list[str] | None = None
    while size >= smallest:  # largest size that fits (sizes shrink by 8 % per try)
        font = _font(path, size)
        lines = _wrap(words_by_line, font, box_w)
        if lines is not None and len(lines) * size * 1.25 <= box_h:
            break
        lines = None
        size = int(size * 0.92) if size > smallest else smallest - 1
    if lines is None:
        raise InputError(
            f"text too long for the card: it does not fit {width}x{height} even at "
            f"{smallest} px letters; shorten it or break it into fewer words per line"
        )
    font = _font(path, size)
    base = (
        _gradient(height, width, *gradient)
        if background is None
        else _cover(np.asarray(background, dtype=np.uint8), height, width)
    )
    card = Image.fromarray(np.ascontiguousarray(base))
    stroke = max(1, round(size / 14))
    line_height = size * 1.25
    top = (height - len(lines) * line_height) / 2
    # Shadow: the letters' silhouette, blurred, offset down-right, on the background plane.
    shadow = Image.new("L", (width, height), 0)
    shadow_draw = ImageDraw.Draw(shadow)
    offset = max(2, round(size / 10))
    masks = []
    for index, line in enumerate(lines):
        x = width / 2
        y = top + (index + 0.5) * line_height
        shadow_draw.text((x + offset, y + offset), line, font=font, anchor="mm", fill=255,
                         stroke_width=stroke)  # fmt: skip
        mask = Image.new("L", (width, height), 0)
        ImageDraw.Draw(mask).text((x, y), line, font=font, anchor="mm", fill=255,
                                  stroke_width=stroke)  # fmt: skip
        masks.append(np.asarray(mask))
    shadow = shadow.filter(ImageFilter.GaussianBlur(radius=max(1.0, size / 16)))
    darken = 1.0 - 0.6 * np.asarray(shadow, dtype=np.float32)[:, :, None] / 255.0
    pixels = np.rint(np.asarray(card, dtype=np.float32) * darken).astype(np.uint8)
    card = Image.fromarray(pixels)
    draw = ImageDraw.Draw(card)
    for index, line in enumerate(lines):
        draw.text((width / 2, top + (index + 0.5) * line_height), line, font=font, anchor="mm",
                  fill=colour, stroke_width=stroke, stroke_fill=outline_colour)  # fmt: skip
    depth = np.zeros((height, width), dtype=np.float32)
    first, last = layer_depths
    for index, mask in enumerate(masks):
        level = first if len(masks) == 1 else first + (last - first) * index / (len(masks) - 1)
        # Coverage ≥ 1/2 belongs to the letter: anti-aliased fringes stay background.
        depth = np.where(mask >= 128, np.maximum(depth, level), depth)
    return TextCard(
        image=np.asarray(card, dtype=np.uint8).copy(),
        depth=depth.astype(np.float32),
        lines=tuple(lines),
        font_size=size,
    )
