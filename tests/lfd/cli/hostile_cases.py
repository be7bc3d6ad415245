"""The hostile corpus: bad inputs and conditions, each with the one-line answer lfd must give.

Each :class:`Case` is run by ``test_hostile_corpus.py`` as ``python -m lfd ARGV`` in a
fresh folder (``{d}`` in the arguments) that its ``setup`` fills with real files. The
test checks the exit status, that stderr is exactly one line holding ``message`` (case
does not matter), that no traceback appears, that the command ends within ``timeout``
seconds, and that every file that existed before is byte for byte unchanged (and, for a
failure, that no output or temporary file was left behind).

Cases marked ``xfail`` are failures found in files another part of the project owns (the
device layer); they are strict, so they flip to errors once fixed.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import stat
import struct
import subprocess
import sys
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from lfd.profiles import load_template
from lfd.profiles.looking_glass import profile_to_visual_json

__all__ = ["CASES", "Case", "Outcome", "run_case", "verdict"]

REPO_ROOT = Path(__file__).resolve().parents[3]

#: Where an output lands when it should be refused (placeholders: {d} = the case folder).
UNIT_SERIAL = "LKG-P12345"


@dataclass(frozen=True)
class Case:
    """One hostile case (see the module docstring)."""

    name: str
    argv: tuple[str, ...]
    status: int
    message: str
    setup: Callable[[Path], None] | None = None
    env: dict[str, str | None] = field(default_factory=dict)
    #: Generous: on a loaded 2-core machine a heavy command takes seconds to start; the
    #: limit is there to catch hangs.
    timeout: float = 40.0
    xfail: str | None = None
    #: Needs ``chattr +i`` (root ignores permission bits): made immutable before the run.
    immutable: tuple[str, ...] = ()
    #: How the one stderr line of a non-zero exit starts: ``lfd: uncertain: `` for a
    #: calibration that is written for a next pass but not vouched for (exit 1).
    line: str = "lfd: error: "
    #: Outputs such a command writes all the same (names in the case folder).
    leaves: tuple[str, ...] = ()


# --------------------------------------------------------------------------- builders


def write(d: Path, name: str, content: bytes | str) -> Path:
    path = d / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(content.encode() if isinstance(content, str) else content)
    return path


def visual(**changes: object) -> dict[str, object]:
    """A valid Looking Glass Portrait ``visual.json`` object, with fields changed."""
    document = profile_to_visual_json(load_template("lkg-portrait"))
    document["serial"] = UNIT_SERIAL
    for key, value in changes.items():
        if value is _DROP:
            document.pop(key, None)
        else:
            document[key] = value
    return document


_DROP = object()


def visual_file(name: str = "p.json", **changes: object) -> Callable[[Path], None]:
    return lambda d: write(d, name, json.dumps(visual(**changes)))


def raw_file(name: str, content: bytes | str) -> Callable[[Path], None]:
    return lambda d: write(d, name, content)


def lfd_profile_text(**changes: object) -> str:
    document = json.loads(load_template("lkg-portrait").to_json())
    document["identity"]["serial"] = UNIT_SERIAL
    document.update(changes)
    return json.dumps(document)


def png_bytes(width: int = 8, height: int = 8, seed: int = 0) -> bytes:
    image = np.random.default_rng(seed).integers(0, 255, (height, width, 3), dtype=np.uint8)
    ok, encoded = cv2.imencode(".png", image)
    assert ok
    return encoded.tobytes()


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def png_claiming(width: int, height: int) -> bytes:
    """A small, well-formed PNG whose header claims ``width × height`` (the bomb shape)."""
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    body = zlib.compress(b"\0" * 65536, 9)
    return (
        b"\x89PNG\r\n\x1a\n"
        + _chunk(b"IHDR", header)
        + _chunk(b"IDAT", body)
        + _chunk(b"IEND", b"")
    )


def jpeg_claiming(width: int, height: int) -> bytes:
    ok, encoded = cv2.imencode(".jpg", np.zeros((8, 8, 3), np.uint8))
    assert ok
    data = bytearray(encoded.tobytes())
    sof = data.find(b"\xff\xc0")
    data[sof + 5 : sof + 9] = struct.pack(">HH", height, width)
    return bytes(data)


def tiff_claiming(width: int, height: int) -> bytes:
    entries = [(256, 4, 1, width), (257, 4, 1, height), (258, 3, 1, 8), (259, 3, 1, 1)]
    ifd = struct.pack("<H", len(entries))
    for tag, kind, count, value in entries:
        ifd += struct.pack("<HHII", tag, kind, count, value)
    return b"II*\x00" + struct.pack("<I", 8) + ifd + b"\0\0\0\0" + b"\0" * 64


def webp_claiming(width: int, height: int) -> bytes:
    vp8x = b"\0\0\0\0" + (width - 1).to_bytes(3, "little") + (height - 1).to_bytes(3, "little")
    chunk = b"VP8X" + struct.pack("<I", len(vp8x)) + vp8x
    return b"RIFF" + struct.pack("<I", 4 + len(chunk)) + b"WEBP" + chunk


def bmp_claiming(width: int, height: int) -> bytes:
    info = struct.pack("<IiiHHIIiiII", 40, width, height, 1, 24, 0, 0, 2835, 2835, 0, 0)
    return b"BM" + struct.pack("<IHHI", 14 + len(info), 0, 0, 54) + info + b"\0" * 64


def heic_claiming(width: int, height: int) -> bytes:
    ftyp = struct.pack(">I", 24) + b"ftypheic" + b"\0\0\0\0" + b"mif1heic"
    ispe = struct.pack(">I", 20) + b"ispe" + b"\0\0\0\0" + struct.pack(">II", width, height)
    return ftyp + ispe


def several(*steps: Callable[[Path], object]) -> Callable[[Path], None]:
    def run(d: Path) -> None:
        for step in steps:
            step(d)

    return run


def quilt(name: str = "q_qs2x2a0.75.png") -> Callable[[Path], None]:
    return raw_file(name, png_bytes(8, 8))


def tiny_video(name: str = "clip.mp4", frames: int = 3) -> Callable[[Path], None]:
    """A real 32x24 H.264 video made with PyAV (a readable input, so the refusal under
    test is the option's, not the file's)."""

    def make(d: Path) -> None:
        import av
        import numpy as np

        with av.open(str(d / name), "w") as container:
            stream = container.add_stream("libx264", rate=10)
            stream.width, stream.height, stream.pix_fmt = 32, 24, "yuv420p"
            for index in range(frames):
                picture = np.full((24, 32, 3), 40 * index, dtype=np.uint8)
                frame = av.VideoFrame.from_ndarray(picture, format="rgb24")
                container.mux(stream.encode(frame))
            container.mux(stream.encode())

    return make


def fifo(name: str) -> Callable[[Path], None]:
    return lambda d: os.mkfifo(d / name)


def hard_link(target: str, link: str) -> Callable[[Path], None]:
    return lambda d: os.link(d / target, d / link)


def sym_link(target: str, link: str) -> Callable[[Path], None]:
    return lambda d: os.symlink(d / target, d / link)


def stored(serial_in_file: str, stored_as: str) -> Callable[[Path], None]:
    """A store file under ``stored_as``'s key that holds ``serial_in_file``'s profile."""

    def run(d: Path) -> None:
        from lfd.profiles.store import serial_to_key

        document = json.loads(load_template("lkg-portrait").to_json())
        document["identity"]["serial"] = serial_in_file
        document["provenance"]["source"] = "import"
        write(d, f"store/{serial_to_key(stored_as)}.json", json.dumps(document))

    return run


def deep_json(depth: int) -> str:
    return '{"pitch": ' + "[" * depth + "]" * depth + "}"


def views_folder(sizes: list[tuple[int, int]]) -> Callable[[Path], None]:
    def run(d: Path) -> None:
        for index, (width, height) in enumerate(sizes):
            write(d, f"views/view_{index:02d}.png", png_bytes(width, height, index))

    return run


LONG = "x" * 300
SERIAL_10K = "LKG-P" + "9" * 9995
PORTRAIT = "lkg-portrait"
STORE = {"LFD_PROFILE_DIR": "{d}/store"}
NO_DISPLAY = {"DISPLAY": None, "WAYLAND_DISPLAY": None}

# --------------------------------------------------------------------------- cases


def _profiles_cases() -> list[Case]:
    v = "profiles", "validate"
    return [
        Case("validate-missing", (*v, "{d}/absent.json"), 2, "no such file"),
        Case("validate-dev-zero", (*v, "/dev/zero"), 2, "not a regular file", timeout=20),
        Case(
            "validate-fifo", (*v, "{d}/f.json"), 2, "not a regular file", fifo("f.json"), timeout=20
        ),
        Case("validate-folder", (*v, "{d}"), 2, "is a folder"),
        Case("validate-empty", (*v, "{d}/e.json"), 2, "malformed json", raw_file("e.json", "")),
        Case(
            "validate-not-utf8",
            (*v, "{d}/b.json"),
            2,
            "not utf-8",
            raw_file("b.json", b"\xff\xfe{"),
        ),
        Case(
            "validate-over-size-cap",
            (*v, "{d}/big.json"),
            2,
            "limit",
            raw_file("big.json", " " * (5 * 1024 * 1024)),
        ),
        Case(
            "validate-nested-100000",
            (*v, "{d}/deep.json"),
            2,
            "nested too deeply",
            raw_file("deep.json", deep_json(100_000)),
        ),
        Case(
            "validate-400-digit-screenW",
            (*v, "{d}/p.json"),
            2,
            "400 digits",
            raw_file(
                "p.json",
                json.dumps(visual(screenW=0)).replace('"screenW": 0', '"screenW": ' + "9" * 400),
            ),
        ),
        Case(
            "validate-400-digit-DPI",
            (*v, "{d}/p.json"),
            2,
            "400 digits",
            raw_file(
                "p.json", json.dumps(visual(DPI=0)).replace('"DPI": 0', '"DPI": ' + "1" * 400)
            ),
        ),
        Case(
            "validate-nan-pitch",
            (*v, "{d}/p.json"),
            2,
            "field 'pitch'",
            raw_file("p.json", json.dumps(visual(pitch=float("nan")))),
        ),
        Case(
            "validate-infinity",
            (*v, "{d}/p.json"),
            2,
            "field 'center'",
            raw_file("p.json", json.dumps(visual(center=float("inf")))),
        ),
        Case(
            "validate-1e400",
            (*v, "{d}/p.json"),
            2,
            "not a finite number",
            raw_file(
                "p.json",
                json.dumps(visual()).replace('"fringe": {"value": 0.0}', '"fringe": 1e400'),
            ),
        ),
        Case(
            "validate-nan-unknown-field",
            (*v, "{d}/p.json"),
            2,
            "field 'mystery'",
            raw_file("p.json", json.dumps(visual(mystery=float("nan")))),
        ),
        Case(
            "validate-dpi-1e-308",
            (*v, "{d}/p.json"),
            2,
            "pitch'",
            visual_file(DPI={"value": 1e-308}),
        ),
        Case(
            "validate-slope-1e-300",
            (*v, "{d}/p.json"),
            2,
            "pitch'",
            visual_file(slope={"value": 1e-300}),
        ),
        Case(
            "validate-tilt-beyond-a-screen-per-row",
            (*v, "{d}/p.json"),
            2,
            "derived tilt",
            visual_file(slope={"value": 1e-4}, DPI={"value": 1.0}),
        ),
        Case(
            "validate-pitch-subpixel-lenticules",
            (*v, "{d}/p.json"),
            2,
            "pitch'",
            visual_file(pitch={"value": 9000.0}),
        ),
        Case(
            "validate-schema-version-true",
            (*v, "{d}/p.json"),
            2,
            "schema_version",
            raw_file("p.json", lfd_profile_text(schema_version=True)),
        ),
        Case(
            "validate-schema-version-2",
            (*v, "{d}/p.json"),
            2,
            "not supported",
            raw_file("p.json", lfd_profile_text(schema_version=2)),
        ),
        Case(
            "validate-width-as-text",
            (*v, "{d}/p.json"),
            2,
            "panel.width",
            raw_file(
                "p.json",
                lfd_profile_text(
                    panel={**json.loads(lfd_profile_text())["panel"], "width": "1536"}
                ),
            ),
        ),
        Case(
            "validate-json-array",
            (*v, "{d}/p.json"),
            2,
            "expected a json object",
            raw_file("p.json", "[1, 2]"),
        ),
        Case(
            "validate-missing-pitch",
            (*v, "{d}/p.json"),
            2,
            "no pitch/slope",
            visual_file(pitch=_DROP),
        ),
        Case(
            "validate-missing-DPI",
            (*v, "{d}/p.json"),
            2,
            "field 'DPI': required",
            visual_file(DPI=_DROP),
        ),
        Case(
            "validate-fractional-screenW",
            (*v, "{d}/p.json"),
            2,
            "whole number",
            visual_file(screenW={"value": 1536.5}),
        ),
        Case("validate-flag-2", (*v, "{d}/p.json"), 2, "0 or 1", visual_file(invView={"value": 2})),
        Case(
            "validate-slope-zero",
            (*v, "{d}/p.json"),
            2,
            "non-zero",
            visual_file(slope={"value": 0}),
        ),
        Case(
            "validate-bool-pitch",
            (*v, "{d}/p.json"),
            2,
            "expected a number",
            visual_file(pitch={"value": True}),
        ),
        Case(
            "validate-text-pitch",
            (*v, "{d}/p.json"),
            2,
            "expected a number",
            visual_file(pitch="52"),
        ),
        Case(
            "validate-cell-mode-7",
            (*v, "{d}/p.json"),
            2,
            "cellpatternmode",
            visual_file(CellPatternMode={"value": 7}),
        ),
        Case(
            "validate-11-cells",
            (*v, "{d}/p.json"),
            2,
            "at most 10 cells",
            visual_file(subpixelCells=[{}] * 11),
        ),
        Case(
            "validate-serial-number",
            (*v, "{d}/p.json"),
            2,
            "field 'serial'",
            visual_file(serial=12345),
        ),
        Case(
            "validate-screen-100000",
            (*v, "{d}/p.json"),
            2,
            "screenw",
            visual_file(screenW={"value": 100000}),
        ),
        Case(
            "validate-negative-dpi", (*v, "{d}/p.json"), 2, "dpi", visual_file(DPI={"value": -324})
        ),
        Case("validate-name-too-long", (*v, "{d}/" + LONG + ".json"), 2, "file name too long"),
        Case(
            "validate-symlink-loop",
            (*v, "{d}/loop.json"),
            2,
            "symbolic links",
            sym_link("loop.json", "loop.json"),
        ),
        Case("validate-good-control", (*v, "{d}/p.json"), 0, "", visual_file()),
        Case(
            "show-10000-char-name",
            ("profiles", "show", "Z" * 10_000),
            2,
            "no profile named",
            env=STORE,
        ),
        Case(
            "show-10000-char-serial-stored",
            ("profiles", "show", SERIAL_10K),
            0,
            "",
            stored(SERIAL_10K, SERIAL_10K),
            env=STORE,
        ),
        Case(
            "show-unknown", ("profiles", "show", "no-such-unit"), 2, "no profile named", env=STORE
        ),
        Case(
            "show-store-file-under-other-serial",
            ("profiles", "show", "LKG-PAAAAA"),
            2,
            "holds the profile of serial 'LKG-PBBBBB'",
            stored("LKG-PBBBBB", "LKG-PAAAAA"),
            env=STORE,
        ),
        Case(
            "import-serial-20000",
            ("profiles", "import", "{d}/p.json", "--serial", "LKG-P" + "1" * 19995),
            2,
            "identity.serial",
            visual_file(),
            env=STORE,
        ),
        Case(
            "import-redacted-serial",
            ("profiles", "import", "{d}/p.json"),
            2,
            "pass --serial",
            visual_file(serial="LKG-P"),
            env=STORE,
        ),
        Case(
            "import-fifo",
            ("profiles", "import", "{d}/f.json"),
            2,
            "not a regular file",
            fifo("f.json"),
            env=STORE,
            timeout=20,
        ),
        Case(
            "import-under-store-that-is-a-file",
            ("profiles", "import", "{d}/p.json"),
            2,
            "store",
            several(visual_file(), raw_file("store", "not a folder")),
            env=STORE,
        ),
        Case(
            "export-onto-input",
            ("profiles", "export", "{d}/p.json", "-o", "{d}/p.json"),
            2,
            "same file as the input",
            visual_file(),
        ),
        Case(
            "export-onto-hard-link",
            ("profiles", "export", "{d}/p.json", "-o", "{d}/link.json"),
            2,
            "same file as the input",
            several(visual_file(), hard_link("p.json", "link.json")),
        ),
        Case(
            "export-onto-symlink",
            ("profiles", "export", "{d}/p.json", "-o", "{d}/link.json"),
            2,
            "same file as the input",
            several(visual_file(), sym_link("p.json", "link.json")),
        ),
        Case(
            "export-onto-store-file",
            (
                "profiles",
                "export",
                "LKG-PAAAAA",
                "--format",
                "looking-glass",
                "-o",
                "{d}/store/LKG-PAAAAA.json",
            ),
            2,
            "same file as the input",
            stored("LKG-PAAAAA", "LKG-PAAAAA"),
            env=STORE,
        ),
        Case(
            "export-under-regular-file",
            ("profiles", "export", PORTRAIT, "-o", "{d}/afile/p.json"),
            2,
            "a part of the path is a file",
            raw_file("afile", "x"),
        ),
        Case(
            "export-name-too-long",
            ("profiles", "export", PORTRAIT, "-o", "{d}/" + LONG + ".json"),
            2,
            "file name too long",
        ),
        Case(
            "export-into-sysfs",
            ("profiles", "export", PORTRAIT, "-o", "/sys/lfd-hostile.json"),
            2,
            "/sys/lfd-hostile.json",
        ),
        Case(
            "export-into-immutable-folder",
            ("profiles", "export", PORTRAIT, "-o", "{d}/ro/new/p.json"),
            2,
            "not writable",
            raw_file("ro/keep", "x"),
            immutable=("ro",),
        ),
    ]


def _image_cases() -> list[Case]:
    i = "interlace"
    o = ("--profile", PORTRAIT)
    q = "{d}/q_qs2x2a0.75.png"
    return [
        Case("interlace-onto-input", (i, q, *o, "-o", q), 2, "same file as the input", quilt()),
        Case(
            "interlace-onto-hard-link",
            (i, q, *o, "-o", "{d}/l.png"),
            2,
            "same file as the input",
            several(quilt(), hard_link("q_qs2x2a0.75.png", "l.png")),
        ),
        Case(
            "interlace-onto-symlink",
            (i, q, *o, "-o", "{d}/l.png"),
            2,
            "same file as the input",
            several(quilt(), sym_link("q_qs2x2a0.75.png", "l.png")),
        ),
        Case(
            "interlace-onto-profile",
            (i, q, "--profile", "{d}/prof.png", "-o", "{d}/prof.png"),
            2,
            "same file as the input",
            several(quilt(), visual_file("prof.png")),
        ),
        Case(
            "interlace-onto-view-in-folder",
            (i, "{d}/views", *o, "--cols", "2", "--rows", "1", "-o", "{d}/views/view_00.png"),
            2,
            "same file as the input",
            views_folder([(4, 4), (4, 4)]),
        ),
        Case(
            "interlace-qs0x0a0",
            (i, "{d}/q_qs0x0a0.png", *o, "-o", "{d}/o.png"),
            2,
            "impossible",
            quilt("q_qs0x0a0.png"),
        ),
        Case(
            "interlace-qs2x2a0",
            (i, "{d}/q_qs2x2a0.png", *o, "-o", "{d}/o.png"),
            2,
            "aspect 0",
            quilt("q_qs2x2a0.png"),
        ),
        Case(
            "interlace-png-100000x100000",
            (i, "{d}/b_qs2x2.png", *o, "-o", "{d}/o.png"),
            2,
            "100000x100000",
            raw_file("b_qs2x2.png", png_claiming(100_000, 100_000)),
            timeout=20,
        ),
        Case(
            "interlace-jpeg-65535x65535",
            (i, "{d}/b_qs2x2.jpg", *o, "-o", "{d}/o.png"),
            2,
            "65535x65535",
            raw_file("b_qs2x2.jpg", jpeg_claiming(65535, 65535)),
            timeout=20,
        ),
        Case(
            "interlace-tiff-100000x100000",
            (i, "{d}/b_qs2x2.tif", *o, "-o", "{d}/o.png"),
            2,
            "100000x100000",
            raw_file("b_qs2x2.tif", tiff_claiming(100_000, 100_000)),
            timeout=20,
        ),
        Case(
            "interlace-webp-16000x16000",
            (i, "{d}/b_qs2x2.webp", *o, "-o", "{d}/o.png"),
            2,
            "16000x16000",
            raw_file("b_qs2x2.webp", webp_claiming(16000, 16000)),
            timeout=20,
        ),
        Case(
            "interlace-bmp-50000x50000",
            (i, "{d}/b_qs2x2.bmp", *o, "-o", "{d}/o.png"),
            2,
            "50000x50000",
            raw_file("b_qs2x2.bmp", bmp_claiming(50_000, 50_000)),
            timeout=20,
        ),
        Case(
            "interlace-heic-20000x20000",
            (i, "{d}/b_qs2x2.heic", *o, "-o", "{d}/o.png"),
            2,
            "20000x20000",
            raw_file("b_qs2x2.heic", heic_claiming(20_000, 20_000)),
            timeout=20,
        ),
        Case(
            "interlace-png-0x0-header",
            (i, "{d}/b_qs2x2.png", *o, "-o", "{d}/o.png"),
            2,
            "empty",
            raw_file("b_qs2x2.png", png_claiming(0, 0)),
        ),
        Case(
            "interlace-truncated-png",
            (i, "{d}/t_qs2x2.png", *o, "-o", "{d}/o.png"),
            2,
            "not a readable image",
            raw_file("t_qs2x2.png", png_bytes(64, 64)[:60]),
        ),
        Case(
            "interlace-random-bytes",
            (i, "{d}/r_qs2x2.png", *o, "-o", "{d}/o.png"),
            2,
            "not a readable image",
            raw_file("r_qs2x2.png", np.random.default_rng(1).bytes(4096)),
        ),
        Case(
            "interlace-dev-zero",
            (i, "/dev/zero", *o, "--cols", "2", "--rows", "2", "-o", "{d}/o.png"),
            2,
            "not a regular file",
            timeout=20,
        ),
        Case(
            "interlace-fifo",
            (i, "{d}/f_qs2x2.png", *o, "-o", "{d}/o.png"),
            2,
            "not a regular file",
            fifo("f_qs2x2.png"),
            timeout=20,
        ),
        Case(
            "interlace-output-under-file",
            (i, q, *o, "-o", "{d}/afile/o.png"),
            2,
            "a part of the path is a file",
            several(quilt(), raw_file("afile", "x")),
            timeout=20,
        ),
        Case(
            "interlace-output-bmp",
            (i, q, *o, "-o", "{d}/o.bmp"),
            2,
            "unknown output format",
            quilt(),
        ),
        Case(
            "interlace-missing-input",
            (i, "{d}/none_qs2x2.png", *o, "-o", "{d}/o.png"),
            2,
            "no such file",
        ),
        Case(
            "interlace-cols-0",
            (i, q, *o, "--cols", "0", "--rows", "2", "-o", "{d}/o.png"),
            2,
            "--cols",
            quilt(),
        ),
        Case(
            "interlace-cols-100000",
            (i, q, *o, "--cols", "100000", "--rows", "2", "-o", "{d}/o.png"),
            2,
            "--cols",
            quilt(),
        ),
        Case(
            "interlace-cols-without-rows",
            (i, q, *o, "--cols", "2", "-o", "{d}/o.png"),
            2,
            "go together",
            quilt(),
        ),
        Case(
            "interlace-empty-folder",
            (i, "{d}/views", *o, "-o", "{d}/o.png"),
            2,
            "no view images",
            lambda d: (d / "views").mkdir(),
        ),
        Case(
            "interlace-views-of-two-sizes",
            (i, "{d}/views", *o, "--cols", "2", "--rows", "1", "-o", "{d}/o.png"),
            2,
            "but view_00.png is",
            views_folder([(4, 4), (6, 4)]),
        ),
        Case(
            "interlace-profile-dpi-1e-308",
            (i, q, "--profile", "{d}/p.json", "-o", "{d}/o.png"),
            2,
            "pitch'",
            several(quilt(), visual_file(DPI={"value": 1e-308})),
        ),
        Case(
            "interlace-unknown-profile",
            (i, q, "--profile", "nope", "-o", "{d}/o.png"),
            2,
            "no profile named",
            quilt(),
            env=STORE,
        ),
    ]


def _convert_cases() -> list[Case]:
    c = "convert"
    pic = "{d}/pic.png"
    pic_file = raw_file("pic.png", png_bytes(16, 16))
    return [
        Case("convert-onto-input", (c, pic, "-o", pic), 2, "same file as the input", pic_file),
        Case(
            "convert-quilt-onto-input",
            (c, "{d}/q_qs8x6a0.75.png", "-o", "{d}/o.png", "--quilt", "{d}/q_qs8x6a0.75.png"),
            2,
            "same file as the input",
            raw_file("q_qs8x6a0.75.png", png_bytes(16, 16)),
        ),
        Case(
            "convert-quilt-renamed-onto-input",
            (c, "{d}/q_qs8x6a0.75.png", "-o", "{d}/o.png", "--quilt", "{d}/q.png"),
            2,
            "where outputs of that name are written",
            raw_file("q_qs8x6a0.75.png", png_bytes(16, 16)),
        ),
        Case(
            "convert-quilt-standard-name-onto-input",
            (c, "{d}/o_qs8x6a0.75.png", "-o", "{d}/o.png", "--quilt", "{d}"),
            2,
            "where outputs of that name are written",
            raw_file("o_qs8x6a0.75.png", png_bytes(16, 16)),
        ),
        Case(
            "convert-rgbd-out-onto-depth",
            (c, pic, "-o", "{d}/o.png", "--depth", "{d}/depth.png", "--rgbd-out", "{d}/depth.png"),
            2,
            "same file as the input",
            several(pic_file, raw_file("depth.png", png_bytes(16, 16, 3))),
        ),
        Case(
            "convert-preview-onto-symlinked-input",
            (c, pic, "-o", "{d}/o.png", "--preview", "{d}/p.gif"),
            2,
            "same file as the input",
            several(pic_file, sym_link("pic.png", "p.gif")),
        ),
        Case(
            "convert-two-outputs-one-file",
            (c, pic, "-o", "{d}/o.png", "--rgbd-out", "{d}/o.png"),
            2,
            "named twice",
            pic_file,
        ),
        Case(
            "convert-views-dir-holds-input",
            (c, "{d}/v/view_00.png", "-o", "{d}/o.png", "--views-dir", "{d}/v"),
            2,
            "where outputs of that name are written",
            raw_file("v/view_00.png", png_bytes(16, 16)),
        ),
        Case(
            "convert-png-100000x100000",
            (c, "{d}/b.png", "-o", "{d}/o.png"),
            2,
            "100000x100000",
            raw_file("b.png", png_claiming(100_000, 100_000)),
            timeout=20,
        ),
        Case(
            "convert-depth-100000x100000",
            (c, pic, "-o", "{d}/o.png", "--depth", "{d}/d.png"),
            2,
            "100000x100000",
            several(pic_file, raw_file("d.png", png_claiming(100_000, 100_000))),
            timeout=20,
        ),
        Case(
            "convert-depth-pfm-huge-numbers",
            (c, pic, "-o", "{d}/o.png", "--depth", "{d}/d.pfm"),
            2,
            "not a pfm file",
            several(pic_file, raw_file("d.pfm", b"Pf\n" + b"9" * 5000 + b" 1\n-1\n")),
            timeout=20,
        ),
        Case(
            "convert-depth-npy-pickle",
            (c, pic, "-o", "{d}/o.png", "--depth", "{d}/d.npy"),
            2,
            "not a readable .npy",
            several(
                pic_file,
                lambda d: np.save(
                    d / "d.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True
                ),
            ),
            timeout=20,
        ),
        Case(
            "convert-depthiness-nan",
            (c, pic, "-o", "{d}/o.png", "--depthiness", "nan"),
            2,
            "not a finite number",
            pic_file,
        ),
        Case(
            "convert-depthiness-inf",
            (c, pic, "-o", "{d}/o.png", "--depthiness", "inf"),
            2,
            "not a finite number",
            pic_file,
        ),
        Case(
            "convert-depthiness-1e9",
            (c, pic, "-o", "{d}/o.png", "--depthiness", "1e9"),
            2,
            "--depthiness",
            pic_file,
        ),
        Case(
            "convert-depth-invalid-nan",
            (c, pic, "-o", "{d}/o.png", "--depth-invalid", "nan"),
            2,
            "not a finite number",
            pic_file,
        ),
        Case(
            "convert-views-0", (c, pic, "-o", "{d}/o.png", "--views", "0"), 2, "--views", pic_file
        ),
        Case(
            "convert-preview-bad-extension",
            (c, pic, "-o", "{d}/o.png", "--preview", "{d}/p.avi"),
            2,
            "a preview is",
            pic_file,
            timeout=20,
        ),
        Case(
            "convert-rgbd-and-depth",
            (c, pic, "-o", "{d}/o.png", "--rgbd-input", "--depth", pic),
            2,
            "not both",
            pic_file,
        ),
        Case("convert-missing-input", (c, "{d}/none.png", "-o", "{d}/o.png"), 2, "no such file"),
        Case(
            "convert-input-dev-zero",
            (c, "/dev/zero", "-o", "{d}/o.png"),
            2,
            "not a regular file",
            timeout=20,
        ),
    ]


def _convert_output_cases() -> list[Case]:
    c = ("convert", "{d}/pic.png")
    pic_file = several(raw_file("pic.png", png_bytes(16, 16)), raw_file("afile", "x"))
    return [
        Case(
            "convert-out-under-file",
            (*c, "-o", "{d}/afile/p.png"),
            2,
            "a part of the path is a file",
            pic_file,
        ),
        Case(
            "convert-preview-under-file",
            (*c, "-o", "{d}/o.png", "--preview", "{d}/afile/x.gif"),
            2,
            "a part of the path is a file",
            pic_file,
        ),
        Case(
            "convert-views-dir-under-file",
            (*c, "-o", "{d}/o.png", "--views-dir", "{d}/afile/v"),
            2,
            "a part of the path is a file",
            pic_file,
        ),
        Case(
            "convert-quilt-under-file",
            (*c, "-o", "{d}/o.png", "--quilt", "{d}/afile/q.png"),
            2,
            "a part of the path is a file",
            pic_file,
        ),
        Case(
            "convert-out-name-too-long",
            (*c, "-o", "{d}/" + LONG + ".png"),
            2,
            "file name too long",
            pic_file,
            timeout=60,
        ),
        Case(
            "convert-views-dir-in-immutable-folder",
            (*c, "-o", "{d}/o.png", "--views-dir", "{d}/ro/v"),
            2,
            "not writable",
            several(pic_file, raw_file("ro/keep", "x")),
            immutable=("ro",),
            timeout=60,
        ),
        Case(
            "interlace-out-name-too-long",
            (
                "interlace",
                "{d}/q_qs2x2a0.75.png",
                "--profile",
                PORTRAIT,
                "-o",
                "{d}/" + LONG + ".png",
            ),
            2,
            "file name too long",
            quilt(),
            timeout=60,
        ),
    ]


def _views_cases() -> list[Case]:
    base = ("views", "{d}/pic.png", "--depth", "{d}/depth.png", "--depth-kind", "disparity")
    files = several(
        raw_file("pic.png", png_bytes(16, 16)), raw_file("depth.png", png_bytes(16, 16, 2))
    )
    many = ",".join(["0"] * 30_000)  # 60 kB: one argument may hold at most 128 kB (Linux)
    return [
        Case(
            "views-out-under-file",
            (*base, "--positions", "0,1", "--out", "{d}/afile/sub"),
            2,
            "a part of the path is a file",
            several(files, raw_file("afile", "x")),
            timeout=20,
        ),
        Case(
            "views-out-holds-input",
            (
                "views",
                "{d}/view_00.png",
                "--depth",
                "{d}/depth.png",
                "--depth-kind",
                "disparity",
                "--positions",
                "0",
                "--out",
                "{d}",
            ),
            2,
            "where outputs of that name are written",
            several(
                raw_file("view_00.png", png_bytes(16, 16)),
                raw_file("depth.png", png_bytes(16, 16, 2)),
            ),
        ),
        Case(
            "views-positions-30000",
            (*base, "--positions", many, "--out", "{d}/o"),
            2,
            "at most 256",
            files,
        ),
        Case(
            "views-positions-nan",
            (*base, "--positions", "0,nan", "--out", "{d}/o"),
            2,
            "not finite",
            files,
        ),
        Case(
            "views-positions-empty",
            (*base, "--positions", ",", "--out", "{d}/o"),
            2,
            "at least one number",
            files,
        ),
        Case(
            "views-positions-text",
            (*base, "--positions", "left", "--out", "{d}/o"),
            2,
            "not a number",
            files,
        ),
        Case(
            "views-disparity-scale-inf",
            (*base, "--positions", "0", "--disparity-scale", "inf", "--out", "{d}/o"),
            2,
            "not a finite number",
            files,
        ),
        Case(
            "views-fx-nan",
            (*base, "--positions", "0", "--fx", "nan", "--out", "{d}/o"),
            2,
            "not a finite number",
            files,
        ),
        Case(
            "views-fx-negative",
            (*base, "--positions", "0", "--fx", "-5", "--out", "{d}/o"),
            2,
            "--fx",
            files,
        ),
        Case(
            "views-depth-not-an-image",
            (*base[:3], "{d}/depth.txt", *base[4:], "--positions", "0", "--out", "{d}/o"),
            2,
            "not a readable image",
            several(files, raw_file("depth.txt", "hello")),
            timeout=20,
        ),
    ]


def _device_cases() -> list[Case]:
    return [
        Case(
            "show-no-display",
            ("show", "{d}/p.png", "--seconds", "0.1"),
            2,
            "display",
            raw_file("p.png", png_bytes()),
            env=NO_DISPLAY,
        ),
        Case(
            "show-seconds-nan",
            ("show", "{d}/p.png", "--seconds", "nan"),
            2,
            "not a finite number",
            raw_file("p.png", png_bytes()),
        ),
        Case(
            "show-seconds-negative",
            ("show", "{d}/p.png", "--seconds", "-1"),
            2,
            "--seconds",
            raw_file("p.png", png_bytes()),
        ),
        Case(
            "show-seconds-inf",
            ("show", "{d}/p.png", "--seconds", "inf"),
            2,
            "not a finite number",
            raw_file("p.png", png_bytes()),
        ),
        Case("info-unknown-scheme", ("info", "ftp://panel"), 2, "unknown scheme"),
        Case("info-unknown-option", ("info", "hid://04d8:ef7e?colour=red"), 2, "colour"),
        Case("info-empty-url", ("info", ""), 2, "invalid device url"),
        Case("info-timeout-negative", ("info", "virtual://x", "--timeout", "-1"), 2, "--timeout"),
        Case(
            "info-timeout-inf",
            ("info", "virtual://x", "--timeout", "inf"),
            2,
            "not a finite number",
        ),
        Case(
            "info-timeout-nan",
            ("info", "virtual://x", "--timeout", "nan"),
            2,
            "not a finite number",
        ),
        Case("info-timeout-zero", ("info", "virtual://x", "--timeout", "0"), 2, "--timeout"),
        Case("detect-timeout-negative", ("detect", "--timeout", "-1"), 2, "--timeout"),
        Case("info-file-url-missing", ("info", "file://{d}/absent.json"), 2, "absent.json"),
        Case("info-file-url-dev-zero", ("info", "file:///dev/zero"), 2, "/dev/zero", timeout=20),
        Case("info-volume-missing", ("info", "volume://{d}/nothing"), 2, "nothing"),
        Case("info-serial-port-missing", ("info", "serial://{d}/ttyNONE"), 2, "ttynone"),
        Case(
            "detect-emulate-bad-profile",
            ("detect", "--no-monitors", "--emulate", "gen1=no-such-model"),
            2,
            "no profile named",
            env=STORE,
        ),
        Case(
            "detect-emulate-spec-not-json",
            ("detect", "--no-monitors", "--emulate", "{d}/spec.json"),
            2,
            "spec.json",
            raw_file("spec.json", "{not json"),
        ),
        Case(
            "detect-emulate-spec-not-utf8",
            ("detect", "--no-monitors", "--emulate", "{d}/spec.json"),
            2,
            "utf-8",
            raw_file("spec.json", b"\xff\xfe\x00{"),
        ),
        Case(
            "detect-emulate-fault-kind-not-injectable",
            ("detect", "--no-monitors", "--emulate", "{d}/spec.json"),
            2,
            "cannot inject",
            raw_file(
                "spec.json",
                json.dumps(
                    {
                        "spec": "1.0",
                        "protocol": "gen1",
                        "profile": PORTRAIT,
                        "faults": {"spec": "1.0", "faults": [{"kind": "busy"}]},
                    }
                ),
            ),
        ),
        Case(
            "emulate-seconds-nan",
            ("emulate", "serial", "--seconds", "nan"),
            2,
            "not a finite number",
        ),
        Case(
            "emulate-seconds-inf",
            ("emulate", "serial", "--seconds", "inf"),
            2,
            "not a finite number",
        ),
        Case("emulate-seconds-negative", ("emulate", "serial", "--seconds", "-1"), 2, "--seconds"),
        Case(
            "emulate-faults-missing",
            ("emulate", "serial", "--seconds", "0", "--faults", "{d}/none.json"),
            2,
            "none.json",
        ),
        Case(
            "emulate-faults-not-utf8",
            ("emulate", "serial", "--seconds", "0", "--faults", "{d}/f.json"),
            2,
            "utf-8",
            raw_file("f.json", b"\xff\xfe\x00"),
        ),
        Case(
            "emulate-faults-fifo",
            ("emulate", "serial", "--seconds", "0", "--faults", "{d}/f.json"),
            2,
            "not a regular file",
            fifo("f.json"),
            timeout=20,
        ),
        Case(
            "emulate-faults-unknown-kind",
            ("emulate", "serial", "--seconds", "0", "--faults", "{d}/f.json"),
            2,
            "kind",
            raw_file("f.json", json.dumps({"spec": "1.0", "faults": [{"kind": "gremlins"}]})),
        ),
    ]


def _more_cases() -> list[Case]:
    return [
        Case(
            "demo-out-under-file",
            ("demo", "--out", "{d}/afile/demo"),
            2,
            "a part of the path is a file",
            raw_file("afile", "x"),
        ),
        Case(
            "demo-out-in-immutable-folder",
            ("demo", "--out", "{d}/ro/demo"),
            2,
            "cannot create the folder",
            raw_file("ro/keep", "x"),
            immutable=("ro",),
        ),
        Case(
            "interlace-profile-name-too-long",
            ("interlace", "{d}/q_qs2x2a0.75.png", "--profile", "Q" * 300, "-o", "{d}/o.png"),
            2,
            "no profile named",
            quilt(),
            env=STORE,
        ),
        Case(
            "import-name-too-long",
            ("profiles", "import", "{d}/" + LONG + ".json"),
            2,
            "file name too long",
            env=STORE,
        ),
        Case(
            "import-dev-zero",
            ("profiles", "import", "/dev/zero"),
            2,
            "not a regular file",
            env=STORE,
            timeout=20,
        ),
    ]


def _calibrate_cases() -> list[Case]:
    solve = ("calibrate", "solve", "--profile", PORTRAIT)
    return [
        Case(
            "calibrate-solve-missing-patterns",
            (*solve, "--patterns", "{d}/none", "--captures", "{d}", "--out", "{d}/o.json"),
            2,
            "--patterns",
        ),
        Case(
            "calibrate-solve-empty-folders",
            (*solve, "--patterns", "{d}/p", "--captures", "{d}/c", "--out", "{d}/o.json"),
            2,
            "manifest",
            lambda d: ((d / "p").mkdir(), (d / "c").mkdir()),
            timeout=20,
        ),
        Case(
            "calibrate-solve-out-onto-capture",
            (*solve, "--patterns", "{d}/p", "--captures", "{d}/c", "--out", "{d}/c/coarse-0.png"),
            2,
            "same file as the input",
            several(raw_file("p/manifest.json", "{}"), raw_file("c/coarse-0.png", png_bytes())),
        ),
        Case(
            "calibrate-patterns-out-under-file",
            ("calibrate", "patterns", "--profile", PORTRAIT, "--out", "{d}/afile/pat"),
            2,
            "afile",
            raw_file("afile", "x"),
            timeout=20,
        ),
        Case(
            "calibrate-patterns-steps-0",
            ("calibrate", "patterns", "--profile", PORTRAIT, "--out", "{d}/pat", "--steps", "0"),
            2,
            "--steps",
        ),
        Case(
            "calibrate-tone-levels-1",
            (
                "calibrate",
                "tone",
                "patterns",
                "--profile",
                PORTRAIT,
                "--out",
                "{d}/pat",
                "--levels",
                "1",
            ),
            2,
            "--levels",
        ),
        Case(
            "calibrate-live-passes-0",
            (
                "calibrate",
                "--camera",
                "0",
                "--profile",
                PORTRAIT,
                "--out",
                "{d}/o.json",
                "--passes",
                "0",
            ),
            2,
            "--passes",
        ),
        Case(
            "calibrate-camera-distance-nan",
            (
                *solve,
                "--patterns",
                "{d}",
                "--captures",
                "{d}",
                "--out",
                "{d}/o.json",
                "--camera-distance",
                "nan",
            ),
            2,
            "not a finite number",
        ),
        *_distance_sd_cases(solve),
        Case(
            "calibrate-live-camera-distance-sd-inf",
            (
                "calibrate",
                "--camera",
                "0",
                "--profile",
                PORTRAIT,
                "--out",
                "{d}/o.json",
                "--camera-distance",
                "400+-inf",
            ),
            2,
            "not a finite number",
        ),
        Case(
            "calibrate-tone-solve-dark-noisy-uncertain",
            (
                "calibrate",
                "tone",
                "solve",
                "--profile",
                "{d}/true.json",
                "--patterns",
                "{d}/tone",
                "--captures",
                "{d}/noisy",
                "--out",
                "{d}/o.json",
            ),
            1,
            "(target 0.5): the photos' noise",
            noisy_tone_captures,
            line="lfd: uncertain: tone ",
            leaves=("o.json",),
            timeout=90,
        ),
    ]


def _distance_sd_cases(solve: tuple[str, ...]) -> list[Case]:
    """A told camera distance's 1σ (``MM±SD``, ``--camera-distance-sd``), malformed."""
    folders = ("--patterns", "{d}", "--captures", "{d}", "--out", "{d}/o.json")
    cases = [
        ("calibrate-camera-distance-sd-empty", ("400±",), "give the 1σ after ±"),
        ("calibrate-camera-distance-sd-nan", ("400±nan",), "not a finite number"),
        ("calibrate-camera-distance-sd-negative", ("400+-" + "-3",), "not in the range"),
        ("calibrate-camera-distance-sd-as-large", ("400±400",), "is no measurement of 400"),
        ("calibrate-camera-distance-sd-twice", ("400±5", "--camera-distance-sd", "5"),
         "give the distance's 1σ once"),
        ("calibrate-camera-distance-sd-option-too-large", ("40", "--camera-distance-sd", "40"),
         "is no measurement of 40"),
    ]  # fmt: skip
    return [
        Case(name, (*solve, *folders, "--camera-distance", *rest), 2, message)
        for name, rest, message in cases
    ] + [
        Case("calibrate-camera-distance-sd-alone",
             (*solve, *folders, "--camera-distance-sd", "5"), 2, "needs --camera-distance"),
    ]  # fmt: skip


def noisy_tone_captures(d: Path) -> None:
    """Tone frames (4 codes) of a small panel photographed dark and noisy: white 4 % of
    the camera's full scale over ambient light, a 600 e⁻ sensor (the solve succeeds but
    its 1σ costs over ΔE00 0.5: uncertain, exit 1)."""
    from calibration.camera import CameraConfig, PanelOptics
    from calibration.tone_patterns import simulate_tone_captures, write_tone_patterns
    from lfd.profiles import save_profile_file

    template = load_template("lkg-portrait")
    small = template.model_dump(mode="json")
    small["panel"].update(width=640, height=480)
    small["lens"].update(pitch=105.12, slope=-7.1423, center=0.4735)  # the Portrait's, x2
    profile = template.model_validate(small)
    save_profile_file(profile, d / "true.json")
    write_tone_patterns(profile, d / "tone", levels=4, brackets=())
    camera = CameraConfig(width=800, height=600, exposure=0.04, ambient=0.05, full_well_e=600)
    simulate_tone_captures(profile, d / "tone", d / "noisy", camera, PanelOptics())


def _playback_and_fleet_cases() -> list[Case]:
    """lfd play, lfd kiosk, lfd models, lfd batch and video conversion: refused before any
    window, download or worker starts (DISPLAY unset: none of these may need one to refuse)."""
    play = ("play", "--profile", PORTRAIT)
    kiosk = ("kiosk", "--profile", PORTRAIT)
    no_display = {"DISPLAY": None}
    junk_video = raw_file("junk.mp4", b"\x00" * 500)
    return [
        Case("play-junk-video", (*play, "{d}/junk.mp4"), 2, "not a readable video", junk_video,
             env=no_display),
        Case("play-missing", (*play, "{d}/missing.mp4"), 2, "no such file", env=no_display),
        Case("play-fast-decode-junk-video", (*play, "{d}/junk.mp4", "--fast-decode"), 2,
             "not a readable video", junk_video, env=no_display),
        Case("play-seconds-nan", (*play, "{d}/q_qs2x2a0.75.png", "--seconds", "nan"), 2,
             "not a finite number", quilt(), env=no_display),
        Case("play-stats-over-input", (*play, "{d}/q_qs2x2a0.75.png", "--stats",
             "{d}/q_qs2x2a0.75.png"), 2, "refusing to overwrite an input", quilt(),
             env=no_display),
        Case("play-fifo", (*play, "{d}/pipe.mp4"), 2, "not a regular file", fifo("pipe.mp4"),
             env=no_display, timeout=20),
        Case("play-cpu-and-gpu", (*play, "{d}/q_qs2x2a0.75.png", "--cpu", "--gpu"), 2,
             "either --cpu or --gpu, not both", quilt(), env=no_display),
        Case("kiosk-cpu-and-gpu", (*kiosk, "{d}", "--cpu", "--gpu"), 2,
             "either --cpu or --gpu, not both", quilt(), env=no_display),
        Case("kiosk-malformed-playlist", (*kiosk, "{d}/bad.json"), 2, "malformed json",
             raw_file("bad.json", "{not json"), env=no_display),
        Case("kiosk-duration-overflow", (*kiosk, "{d}/pl.json"), 2, "capped at 86400",
             raw_file("pl.json", '{"version": 1, "items": [{"source": "a.png", '
                      '"duration": 1e308}]}'), env=no_display),
        Case("kiosk-dev-zero", (*kiosk, "/dev/zero"), 2, "not a playlist", env=no_display,
             timeout=20),
        Case("kiosk-open-timeout-nan", (*kiosk, "{d}", "--fast-decode", "--open-timeout",
             "nan"), 2, "not a finite number", quilt(), env=no_display),
        Case("kiosk-seconds-nan", (*kiosk, "{d}", "--seconds", "nan"), 2,
             "not a finite number", quilt(), env=no_display),
        Case("kiosk-panel-check-nan", (*kiosk, "{d}", "--panel-check", "nan"), 2,
             "not a finite number", quilt(), env=no_display),
        Case("models-unknown", ("models", "fetch", "no-such-model"), 2, "unknown model"),
        Case("models-licence-not-accepted", ("models", "fetch", "depth-anything-v2-large"), 2,
             "--accept-license"),
        Case("batch-manifest-without-source", ("batch", "convert", "--manifest", "{d}/m.csv",
             "--profile", PORTRAIT, "--out", "{d}/out"), 2, "'source' column",
             raw_file("m.csv", "nope,columns\n1,2\n")),
        Case("convert-junk-video", ("convert", "{d}/junk.mp4", "-o", "{d}/panel.mkv"), 2,
             "not a readable video", junk_video),
        Case("convert-video-vda-without-weights", ("convert", "{d}/clip.mp4", "--profile",
             PORTRAIT, "--quilt", "{d}/q.mp4", "--depth-model", "video-depth-anything-small"),
             2, "no Video Depth Anything weights found", tiny_video(),
             env={"LFD_VIDEO_DEPTH_MODEL": "/nonexistent/lfd-vda"}),
        Case("convert-video-420-panel", ("convert", "{d}/junk.mp4", "-o", "{d}/panel.mp4",
             "--pix-fmt", "yuv420p"), 2, "crosstalk", junk_video),
        # click's FloatRange let NaN through (every comparison with NaN is false).
        Case("convert-video-fps-nan", ("convert", "{d}/clip.mp4", "--quilt", "{d}/q.mp4",
             "--fps", "nan"), 2, "not a finite number", tiny_video()),
        Case("convert-video-start-nan", ("convert", "{d}/clip.mp4", "--quilt", "{d}/q.mp4",
             "--start", "nan"), 2, "not a finite number", tiny_video()),
        Case("convert-video-depth-memory-over-1", ("convert", "{d}/clip.mp4", "--quilt",
             "{d}/q.mp4", "--depth-memory", "1.5"), 2, "--depth-memory", tiny_video()),
        Case("bench-yuv-kernels-junk-video", ("bench", "interlace", "--yuv-kernels", "--case",
             "portrait-8x6", "--rounds", "1", "--repeat", "1", "--video", "{d}/junk.mp4"), 2,
             "not a readable video", junk_video),
        Case("bench-yuv-kernels-missing-video", ("bench", "interlace", "--yuv-kernels",
             "--video", "{d}/nope.mp4"), 2, "does not exist"),
    ]  # fmt: skip


def mpo_file(name: str, frames: int = 2, cut: int = 0) -> Callable[[Path], None]:
    """An MPO (multi-picture JPEG, as 3D cameras write) of ``frames`` 32×48 noise images,
    its last ``cut`` bytes cut off."""

    def make(d: Path) -> None:
        import io

        from PIL import Image

        rng = np.random.default_rng(9)
        images = [
            Image.fromarray(rng.integers(0, 256, (32, 48, 3), dtype=np.uint8))
            for _ in range(frames)
        ]
        buffer = io.BytesIO()
        images[0].save(buffer, format="MPO", save_all=True, append_images=images[1:])
        data = buffer.getvalue()
        write(d, name, data[: len(data) - cut])

    return make


def _stereo_cases() -> list[Case]:
    """``lfd convert --stereo pair`` on files that hold no usable pair."""
    pair = ("--stereo", "pair", "-o", "{d}/o.png")
    return [
        Case("convert-stereo-pair-one-image-jpeg", ("convert", "{d}/one.jpg", *pair), 2,
             "holds one image, not a stereo pair", mpo_file("one.jpg", frames=1)),
        Case("convert-stereo-pair-mpo-second-eye-cut", ("convert", "{d}/cut.mpo", *pair), 2,
             "corrupt mpo frame", mpo_file("cut.mpo", cut=200)),
        Case("convert-stereo-pair-png", ("convert", "{d}/p.png", *pair), 2,
             "not a stereo file", raw_file("p.png", png_bytes(48, 32))),
    ]  # fmt: skip


CASES: list[Case] = [
    *_profiles_cases(),
    *_image_cases(),
    *_convert_cases(),
    *_convert_output_cases(),
    *_views_cases(),
    *_device_cases(),
    *_calibrate_cases(),
    *_stereo_cases(),
    *_more_cases(),
    *_playback_and_fleet_cases(),
]


# --------------------------------------------------------------------------- running


@dataclass(frozen=True)
class Outcome:
    """What one case did."""

    status: int | None  # None: killed at its time limit
    stderr: str
    seconds: float
    before: dict[str, str]
    after: dict[str, str]
    skipped: str | None = None


def _snapshot(folder: Path) -> dict[str, str]:
    """SHA-256 of every regular file under ``folder`` (FIFOs and the store's lock skipped)."""
    hashes = {}
    for root, _, files in os.walk(folder):
        for name in files:
            path = Path(root) / name
            if name == ".lock" or not stat.S_ISREG(path.lstat().st_mode):
                continue
            hashes[str(path.relative_to(folder))] = hashlib.sha256(path.read_bytes()).hexdigest()
    return hashes


def _immutable(flag: str, paths: list[Path]) -> bool:
    """Make folders immutable (``+i``) or not (``-i``): ``chattr`` as root, else the mode bits."""
    if not paths:
        return True
    if os.geteuid() != 0:
        for path in paths:
            path.chmod(0o555 if flag == "+i" else 0o755)
        return True
    chattr = shutil.which("chattr")
    if chattr is None:
        return False
    done = subprocess.run([chattr, flag, *map(str, paths)], capture_output=True, check=False)
    return done.returncode == 0


def run_case(case: Case, folder: Path) -> Outcome:
    """Build the case's inputs in ``folder`` (which must not exist) and run it once."""
    folder.mkdir(parents=True)
    if case.setup is not None:
        case.setup(folder)
    argv = [arg.replace("{d}", str(folder)) for arg in case.argv]
    env = {key: value for key, value in os.environ.items() if not key.startswith("LFD_")}
    env["LFD_PROFILE_DIR"] = str(folder / "store")
    for key, value in case.env.items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = value.replace("{d}", str(folder))
    env["PYTHONPATH"] = str(REPO_ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    locked = [folder / name for name in case.immutable]
    if not _immutable("+i", locked):
        return Outcome(None, "", 0.0, {}, {}, skipped="needs chattr +i as root (or non-root)")
    before = _snapshot(folder)
    started = time.monotonic()
    try:
        done = subprocess.run(
            [sys.executable, "-m", "lfd", *argv],
            cwd=folder,
            env=env,
            stdin=subprocess.DEVNULL,
            capture_output=True,
            timeout=case.timeout,
            check=False,
        )
        status, stderr = done.returncode, done.stderr.decode("utf-8", "replace")
    except subprocess.TimeoutExpired as expired:
        status, stderr = None, (expired.stderr or b"").decode("utf-8", "replace")
    except OSError as error:  # the case itself is broken (e.g. an argument over 128 kB)
        status, stderr = -1, f"could not start the command: {error}"
    finally:
        _immutable("-i", locked)
    seconds = time.monotonic() - started
    return Outcome(status, stderr, seconds, before, _snapshot(folder))


def verdict(case: Case, outcome: Outcome) -> list[str]:
    """What is wrong with an outcome (empty: the case is handled as it must be)."""
    if outcome.status is None:
        return [f"still running after {case.timeout} s (a hang)"]
    problems = []
    if "Traceback" in outcome.stderr:
        problems.append("a traceback: " + outcome.stderr[-300:])
    if outcome.status != case.status:
        problems.append(f"exit {outcome.status}, not {case.status}: {outcome.stderr[-300:]}")
    lines = outcome.stderr.strip().splitlines()
    if case.status != 0:
        if len(lines) != 1 or not lines[0].startswith(case.line):
            problems.append(f"not one {case.line.strip()!r} line: {lines}")
        elif case.message.lower() not in lines[0].lower() or "internal error" in lines[0]:
            problems.append(f"{case.message!r} not in {lines[0]!r}")
    changed = sorted(
        name for name in outcome.before if outcome.after.get(name) != outcome.before[name]
    )
    if changed:
        problems.append(f"inputs changed or removed: {changed}")
    left = sorted(set(outcome.after) - set(outcome.before) - set(case.leaves))
    if case.status != 0 and left:
        problems.append(f"a failed command left files behind: {left}")
    return problems
