"""``lfd convert X.mpo`` without ``--stereo pair``: the first eye, and one note saying so."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from conversion.imageio import read_image
from conversion.stereo.pairs import mpo_carries_second_eye
from lfd.cli import main


def _mpo(frames: list[np.ndarray]) -> bytes:
    buffer = io.BytesIO()
    images = [Image.fromarray(f) for f in frames]
    images[0].save(buffer, format="MPO", save_all=True, append_images=images[1:], quality=92)
    return buffer.getvalue()


def test_an_mpo_converted_plainly_says_it_carries_a_second_eye(
    shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # A real stereo pair (Middlebury views 1 and 5) as a two-image MPO, as 3D cameras write.
    scene = shared_data / "middlebury_2005_2006_halfsize" / "Baby1"
    left, right = read_image(scene / "view1.png"), read_image(scene / "view5.png")
    mpo = tmp_path / "baby.mpo"
    mpo.write_bytes(_mpo([left, right]))
    before = mpo.read_bytes()
    capsys.readouterr()
    assert main(["convert", str(mpo), "--views", "9", "-o", str(tmp_path / "p.png")]) == 0
    notes = [line for line in capsys.readouterr().err.splitlines() if "second eye" in line]
    assert len(notes) == 1 and notes[0].endswith(
        "baby.mpo carries a second eye (a stereo MPO): its first image is converted alone; "
        "--stereo pair uses both"
    ), notes
    assert (tmp_path / "p.png").is_file() and mpo.read_bytes() == before
    # With --stereo pair the second eye is used, and nothing says it is not.
    capsys.readouterr()
    assert main(["convert", str(mpo), "--stereo", "pair", "--views", "9",
                 "-o", str(tmp_path / "s.png")]) == 0  # fmt: skip
    assert "second eye" not in capsys.readouterr().err


def test_only_a_second_image_of_the_primarys_size_is_an_eye() -> None:
    rng = np.random.default_rng(5)
    eye = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    assert mpo_carries_second_eye(_mpo([eye, eye[:, ::-1].copy()]))
    # A thumbnail (smaller), a single JPEG, a one-frame MPO, non-JPEG bytes: no eye.
    assert not mpo_carries_second_eye(_mpo([eye, eye[::2, ::2].copy()]))
    plain = io.BytesIO()
    Image.fromarray(eye).save(plain, format="JPEG")
    assert not mpo_carries_second_eye(plain.getvalue())
    assert not mpo_carries_second_eye(_mpo([eye]))
    assert not mpo_carries_second_eye(b"\x89PNG\r\n\x1a\n" + bytes(64))
    # Truncated after the MPF header, or in the second eye: no claim (--stereo pair would
    # refuse it; the converter's reader reports the file).
    whole = _mpo([eye, eye])
    assert not mpo_carries_second_eye(whole[: whole.index(b"MPF\x00") + 40])
    assert not mpo_carries_second_eye(whole[:-100])
