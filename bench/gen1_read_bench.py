"""Gen1 calibration reads: what a checksum-less EEPROM lets through, and what reads cost.

::

    python -m bench.gen1_read_bench [--repeat 15] [--json OUT.json] [--chart docs/gen1_read.png]

Two measurements on the same calibrations (real units' ``visual.json``, read from
``../shared/data/looking_glass_calibration/verbatim/``; the Portrait template otherwise):

**Accuracy: every single-bit error in the stored calibration.** Each bit of the JSON
text in the EEPROM image is flipped in turn, as a cell that reads wrong every time would
be (two agreeing reads cannot see it), and the image goes through what ``lfd detect``
does with a read: JSON decoding, profile validation, and the plausible-range check of
:mod:`lfd.device.plausible`. Each flip ends as

- ``refused (JSON)``: the text no longer parses (or is not UTF-8);
- ``refused (profile)``: the profile validation names a field;
- ``refused (range)``: a value is outside the model's plausible range (the new check);
- ``harmless``: the panel, lens, viewing values and serial are those of the unflipped
  profile (a flip in a field lfd ignores);
- ``WRONG serial``: only the serial differs (the profile would be stored under another key);
- ``WRONG``: a different panel, lens or view cone passes every check: a wrong lens, exit 0.

The same flips are also counted without the range check (the behaviour before it).

**Speed: one read of the calibration through the emulated panel** (``virtual://``, the
real host loop :func:`lfd.device.gen1.read_gen1_calibration`, reply timeout 20 ms), with
stale input drained before *every* request, a drained reply to the page wanted taken as a
read of it (now), or drained only before the first request (before), with
no fault, one late reply, late replies at random (10 % of requests) and three dropped
replies. Reported: requests per read and the median time as a ratio to the floor, the
fault-free read of the same calibration drained once, measured in the same run (two
requests per page and one drain: no read does less). The emulator answers in no time, so
the times here are the host's own work plus the reply timeouts it waits out; on a real
unit each request also costs a USB round trip (a few ms), which favours fewer requests.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import Any

from bench.video_io_bench import cpu_model
from firmware_protocols.errors import ProtocolError as CodecError
from firmware_protocols.looking_glass_hid import (
    LENGTH_HEADER_SIZE,
    decode_calibration_json,
    encode_calibration_json,
    encode_eeprom_image,
)
from lfd.device import gen1
from lfd.device.plausible import check_plausible_calibration
from lfd.emulation import EmulatedGen1Panel, FaultPlan, FaultRule
from lfd.errors import ProfileError, ProtocolError
from lfd.profiles import DisplayProfile, load_template, profile_to_visual_json
from lfd.profiles.looking_glass import profile_from_visual_json
from lfd.transport import attached_device, open_transport

REPO = Path(__file__).resolve().parents[1]
VERBATIM = REPO.parent / "shared" / "data" / "looking_glass_calibration" / "verbatim"
OUTCOMES = (
    "refused (JSON)",
    "refused (profile)",
    "refused (range)",
    "harmless",
    "WRONG serial",
    "WRONG",
)
REPLY_TIMEOUT = 0.02


def calibrations() -> dict[str, dict[str, Any]]:
    """Real units' visual.json by serial, or the Portrait template when the data is absent."""
    found = {}
    for path in sorted(VERBATIM.glob("*.json")):
        data = json.loads(path.read_text(encoding="utf-8"))
        found[str(data.get("serial", path.stem))] = data
    if not found:
        visual = profile_to_visual_json(load_template("lkg-portrait"))
        visual["serial"] = "LKG-P00000"
        found["lkg-portrait template"] = visual
    return found


def classify_flip(image: bytes, reference: tuple[Any, ...], *, range_check: bool) -> str:
    """What a read of ``image`` ends in (one of :data:`OUTCOMES`)."""
    try:
        data = decode_calibration_json([image[i : i + 64] for i in range(0, len(image), 64)])
    except CodecError:
        return "refused (JSON)"
    try:
        profile = profile_from_visual_json(data, source="bench")
    except ProfileError:
        return "refused (profile)"
    if range_check:
        try:
            check_plausible_calibration(profile, source="bench")
        except ProtocolError:
            return "refused (range)"
    if _values(profile) == reference:
        return "harmless"
    if _values(profile)[1:] == reference[1:]:
        return "WRONG serial"
    return "WRONG"


def _values(profile: DisplayProfile) -> tuple[Any, ...]:
    """What a read must get right: serial, then panel, lens and viewing values."""
    return (
        profile.identity.serial,
        profile.panel.model_dump(),
        profile.lens.model_dump(),
        profile.viewing.model_dump(),
    )


def flip_sweep(visual: dict[str, Any]) -> dict[str, Counter[str]]:
    """Outcome counts of every single-bit flip in the JSON text, with and without the check."""
    image = encode_eeprom_image(encode_calibration_json(visual))
    reference = _values(profile_from_visual_json(visual, source="bench"))
    length = int.from_bytes(image[:LENGTH_HEADER_SIZE], "big")
    counts: dict[str, Counter[str]] = {"with range check": Counter(), "without": Counter()}
    for index in range(LENGTH_HEADER_SIZE, LENGTH_HEADER_SIZE + length):
        for bit in range(8):
            flipped = bytearray(image)
            flipped[index] ^= 1 << bit
            with_check = classify_flip(bytes(flipped), reference, range_check=True)
            counts["with range check"][with_check] += 1
            if with_check == "refused (range)":
                counts["without"]["WRONG"] += 1  # it passed every other check
            else:
                counts["without"][with_check] += 1
    return counts


@contextmanager
def drain_first_only() -> Iterator[None]:
    """The read loop as it was: stale reports drained only before the first request."""
    real = gen1._drain_stale_reports
    calls = [0]

    def drain(transport: Any, reader: Any = None) -> int:
        calls[0] += 1
        return real(transport) if calls[0] == 1 else 0

    gen1._drain_stale_reports = drain  # type: ignore[assignment]
    try:
        yield
    finally:
        gen1._drain_stale_reports = real  # type: ignore[assignment]


FAULTS: dict[str, Callable[[], FaultPlan]] = {
    "none": FaultPlan,
    "one late reply": lambda: FaultPlan((FaultRule("late_reply", pages=(1,)),)),
    "late replies 10 %": lambda: FaultPlan(
        (FaultRule("late_reply", count=None, probability=0.1),), seed=5
    ),
    "3 dropped replies": lambda: FaultPlan((FaultRule("drop_reply", count=3, skip=2),)),
}


def time_read(visual: dict[str, Any], plan: FaultPlan, *, old: bool) -> tuple[float, int]:
    """Seconds and requests of one read through a fresh emulated panel."""
    panel = EmulatedGen1Panel(visual, plan)
    with (
        attached_device("bench-gen1", panel) as url,
        open_transport(url) as transport,
        drain_first_only() if old else nullcontext(),
    ):
        started = time.perf_counter()
        result = gen1.read_gen1_calibration(transport, reply_timeout=REPLY_TIMEOUT)
        elapsed = time.perf_counter() - started
    assert result == json.loads(encode_calibration_json(visual))
    return elapsed, panel.requests_received


def read_costs(visual: dict[str, Any], repeat: int) -> list[dict[str, Any]]:
    # The floor: the least work a read can do, measured now: no fault, two requests per
    # page, one drain (before the first request only).
    floor = statistics.median(time_read(visual, FaultPlan(), old=True)[0] for _ in range(repeat))
    rows = []
    for old in (False, True):
        for name, make_plan in FAULTS.items():
            runs = [time_read(visual, make_plan(), old=old) for _ in range(repeat)]
            seconds = statistics.median(t for t, _ in runs)
            rows.append(
                {
                    "policy": "drain before first request" if old else "drain before each request",
                    "fault": name,
                    "requests": statistics.median(r for _, r in runs),
                    "ms": seconds * 1e3,
                    "floor_ms": floor * 1e3,
                    "ratio": seconds / floor,
                }
            )
    return rows


def chart(
    sweeps: dict[str, dict[str, Counter[str]]], rows: list[dict[str, Any]], out: Path
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (left, right) = plt.subplots(1, 2, figsize=(12, 4.8))
    markers = {"drain before each request": "o", "drain before first request": "x"}
    fault_colours = dict(zip(FAULTS, ["#4c72b0", "#dd8452", "#55a868", "#c44e52"], strict=True))
    for row in rows:
        left.scatter(
            row["requests"], row["ratio"], marker=markers[row["policy"]], s=70,
            color=fault_colours[row["fault"]],
            label=f"{row['fault']}, {row['policy']}",
        )  # fmt: skip
    left.set_yscale("log")
    left.set_xlabel("requests per read (floor: 2 per page)")
    left.set_ylabel("read time / floor (fault-free read, one drain)")
    left.set_title("Gen1 read: o drain before each request, x before the first only")
    left.legend(fontsize=6)
    labels, bottoms = [], []
    for serial, counts in sweeps.items():
        for variant, counter in counts.items():
            labels.append(f"{serial}\n{variant}")
            bottoms.append(counter)
    positions = range(len(labels))
    base = [0] * len(labels)
    colours = ["#4c72b0", "#55a868", "#8172b2", "#cccccc", "#dd8452", "#c44e52"]
    for outcome, colour in zip(OUTCOMES, colours, strict=True):
        values = [counter.get(outcome, 0) for counter in bottoms]
        right.bar(positions, values, bottom=base, color=colour, label=outcome)
        base = [b + v for b, v in zip(base, values, strict=True)]
    right.set_xticks(list(positions), labels, fontsize=7)
    right.set_ylabel("single-bit flips of the stored JSON")
    right.set_title("What each flip ends in (accuracy)")
    right.legend(fontsize=7)
    figure.tight_layout()
    temporary = out.with_name(f".{out.name}.tmp.png")
    figure.savefig(temporary, dpi=110)
    temporary.replace(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15, help="reads per case (median)")
    parser.add_argument("--json", type=Path, help="write the figures here")
    parser.add_argument("--chart", type=Path, help="write the chart (PNG) here")
    args = parser.parse_args(argv)
    load = Path("/proc/loadavg").read_text().split()[0] if Path("/proc/loadavg").exists() else "?"
    print(f"CPU: {cpu_model()}; load average {load}")
    sweeps = {}
    for serial, visual in calibrations().items():
        started = time.perf_counter()
        sweeps[serial] = flip_sweep(visual)
        total = sum(sweeps[serial]["with range check"].values())
        seconds = time.perf_counter() - started
        print(f"\n{serial}: {total} single-bit flips ({seconds:.1f} s)")
        for variant, counts in sweeps[serial].items():
            parts = ", ".join(f"{name} {counts.get(name, 0)}" for name in OUTCOMES)
            print(f"  {variant:17s} {parts}")
    visual = next(iter(calibrations().values()))
    rows = read_costs(visual, args.repeat)
    print(f"\nread of {visual.get('serial')}, reply timeout {REPLY_TIMEOUT * 1e3:.0f} ms, "
          f"median of {args.repeat}:")  # fmt: skip
    print(f"  {'policy':28s} {'fault':18s} {'requests':>8s} {'ms':>8s} {'floor ms':>9s} ratio")
    for row in rows:
        print(
            f"  {row['policy']:28s} {row['fault']:18s} {row['requests']:8.0f} "
            f"{row['ms']:8.2f} {row['floor_ms']:9.2f} {row['ratio']:5.2f}"
        )
    if args.json:
        payload = {
            "cpu": cpu_model(),
            "load": load,
            "flips": {s: {k: dict(v) for k, v in c.items()} for s, c in sweeps.items()},
            "reads": rows,
        }
        args.json.write_text(json.dumps(payload, indent=2))
    if args.chart:
        chart(sweeps, rows, args.chart)
        print(f"\nchart: {args.chart}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
