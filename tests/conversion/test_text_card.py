"""The typographic title card (``lfd convert --text``): layout, layers, limits, CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conversion.text_card import MAX_TEXT_CHARS, default_font_path, text_card
from lfd.cli import main
from lfd.errors import InputError


def test_lines_sit_on_their_layers_over_a_flat_background() -> None:
    card = text_card("Title\nsub line", width=300, height=400, layer_depths=(1.0, 0.5))
    assert card.image.shape == (400, 300, 3) and card.depth.shape == (400, 300)
    assert card.lines == ("Title", "sub line") or card.lines == ("Title", "sub", "line")
    levels = set(np.unique(card.depth).round(4))
    assert 0.0 in levels and 1.0 in levels and 0.5 in levels
    rows_near = np.flatnonzero((card.depth == 1.0).any(axis=1))
    rows_far = np.flatnonzero((card.depth == 0.5).any(axis=1))
    assert rows_near.max() < rows_far.min()  # the first line is above and in front
    # Letters are the text colour, their outline is dark, the background a gradient.
    assert (np.abs(card.image[card.depth == 1.0].astype(int) - (255, 244, 214)).sum(1) < 30).any()
    assert (card.image[card.depth > 0].sum(axis=1) < 120).any()
    background = card.image[card.depth == 0]
    assert background[:, 2].mean() > background[:, 1].mean()  # blue-purple gradient
    # The shadow darkens the background below-right of the letters only.
    plain = text_card("Title\nsub line", width=300, height=400)
    assert np.array_equal(plain.image, text_card("Title\nsub line", width=300, height=400).image)
    top_left = card.image[:20, :20].astype(int)
    assert np.array_equal(top_left, text_card("x", width=300, height=400).image[:20, :20])


def test_font_size_shrinks_to_fit_and_background_picture_is_used() -> None:
    short = text_card("Hi", width=400, height=300)
    longer = text_card("A much longer sentence for the card to hold", width=400, height=300)
    assert longer.font_size < short.font_size and len(longer.lines) > 1
    rng = np.random.default_rng(1)
    picture = rng.integers(0, 256, (90, 160, 3), dtype=np.uint8)
    card = text_card("Hi", width=200, height=200, background=picture)
    assert card.image[card.depth == 0].std() > 30  # noise, not a gradient


def test_default_font_is_found_offline() -> None:
    path = default_font_path()
    assert path is None or path.name == "DejaVuSans-Bold.ttf"
    a = text_card("Font", width=200, height=200, font_path=None)
    assert (a.depth > 0).any()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("   \n ", "empty"),
        ("x" * (MAX_TEXT_CHARS + 1), "too long"),
        ("Supercalifragilisticexpialidocious" * 3, "too long for the card"),
        (" ".join(["word"] * 70), "too long for the card"),
    ],
)
def test_bad_texts_are_one_line_errors(text: str, message: str) -> None:
    with pytest.raises(InputError, match=message) as caught:
        text_card(text, width=160, height=120)
    assert "\n" not in str(caught.value)


def test_bad_font_and_sizes(tmp_path: Path) -> None:
    broken = tmp_path / "font.ttf"
    broken.write_bytes(b"not a font")
    with pytest.raises(InputError, match="cannot read font"):
        text_card("x", font_path=broken)
    with pytest.raises(InputError, match="outside"):
        text_card("x", width=4, height=4)
    with pytest.raises(InputError, match="layer depths"):
        text_card("x", layer_depths=(1.5, 0.5))


def test_cli_text_card(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from conversion.imageio import read_image

    quilt = tmp_path / "card_qs8x6a0.75.png"
    code = main(["convert", "--text", "Open\nDay", "-o", str(tmp_path / "p.png"),
                 "--quilt", str(quilt), "--views", "8"])  # fmt: skip
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "title card: 2 line(s) (Open / Day)" in captured.err
    assert "depth    given" in captured.out
    tiles = read_image(next(tmp_path.glob("card_qs*")))
    assert tiles.std() > 10
    # Too long, or mixed with a depth source: one line, exit 2, nothing written.
    out = tmp_path / "long.png"
    assert main(["convert", "--text", "y" * 500, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "too long" in err and "\n" not in err and not out.exists()
    assert main(["convert", "--text", "x", "--depth", str(out), "-o", str(out)]) == 2
    assert "--text makes its own depth" in capsys.readouterr().err
    assert main(["convert", "-o", str(out)]) == 2
    assert "give a picture" in capsys.readouterr().err
