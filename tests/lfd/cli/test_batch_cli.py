"""``lfd batch convert`` end to end: exit statuses, the summary, no Ray, kill -9 and resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lfd.cli import main
from tests.lfd.batch.helpers import ray_session, tiny_profile, write_picture

__all__ = ["ray_session"]  # the session fixture, shared with tests/lfd/batch


def test_without_ray_it_says_how_to_install_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    status = main(["batch", "convert", str(tmp_path), "--profile", "lkg-go", "--out",
                   str(tmp_path / "out")])  # fmt: skip
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and "pip install 'lfd[batch]'" in err


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["missing/"], "no such file or folder"),
        (["--profile", "no-such-model"], "no-such-model"),
        (["--manifest", "m.txt"], "a manifest is .csv or .jsonl"),
        (["--workers", "0"], "--workers"),
    ],
)
def test_usage_errors_are_one_line_exit_2(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    arguments: list[str],
    message: str,
) -> None:
    pytest.importorskip("ray", reason="Ray is the batch extra: pip install 'lfd[batch]'")
    monkeypatch.chdir(tmp_path)
    write_picture(tmp_path / "a.png", 1)
    (tmp_path / "m.txt").write_text("a.png\n")
    if "--profile" not in arguments:
        arguments = [*arguments, "--profile", "lkg-go"]
    if not arguments[0].endswith("/"):
        arguments = ["a.png", *arguments]
    status = main(["batch", "convert", *arguments, "--out", "out"])
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.count("\n") == 1 and message in err
    assert not (tmp_path / "out").exists()


def test_cli_exit_1_with_a_summary_then_0_on_the_rerun(
    ray_session: object, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    profile = tiny_profile(tmp_path, "TINY-0001")
    (tmp_path / "in").mkdir()
    write_picture(tmp_path / "in" / "a.png", 1)
    (tmp_path / "in" / "z.png").write_bytes(b"GIF89a not a png")
    argv = ["batch", "convert", str(tmp_path / "in"), "--profile", str(profile), "--out",
            str(tmp_path / "out"), "--workers", "1"]  # fmt: skip
    assert main(argv) == 1
    out = capsys.readouterr().out
    assert "converted       1" in out and "failed          1" in out
    assert "z.png [convert]" in out and "items/s" in out
    (tmp_path / "in" / "z.png").unlink()
    assert main(argv) == 0
    assert "skipped         1" in capsys.readouterr().out


def test_a_batch_killed_with_sigkill_resumes_with_nothing_half_written(tmp_path: Path) -> None:
    pytest.importorskip("ray", reason="Ray is the batch extra: pip install 'lfd[batch]'")
    from conversion.imageio import read_image

    profile = tiny_profile(tmp_path, "TINY-0001")
    inputs = tmp_path / "in"
    inputs.mkdir()
    for seed in range(8):
        write_picture(inputs / f"p{seed}.png", seed)
    out = tmp_path / "out"
    argv = ["batch", "convert", str(inputs), "--profile", str(profile), "--out", str(out),
            "--workers", "1"]  # fmt: skip
    # A process group of its own: SIGKILL reaches the driver and the Ray it started.
    job = subprocess.Popen(
        [sys.executable, "-m", "lfd", *argv],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "RAY_USAGE_STATS_ENABLED": "0"},
    )
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and job.poll() is None:
            if len(list((out / "TINY-0001").glob("p*.png"))) >= 2:
                break
            time.sleep(0.05)
    finally:
        os.killpg(job.pid, signal.SIGKILL)
        job.wait(30)
    done = list((out / "TINY-0001").glob("p*.png"))
    assert 2 <= len(done) < 8, "the batch should have been killed part way"
    for panel in done:  # every final name holds a whole image
        assert read_image(panel).shape[:2] == (128, 96)

    assert main([*argv, "--resume"]) == 0
    records = [json.loads(line) for line in (out / "batch-report.jsonl").read_text().splitlines()]
    statuses = [r["status"] for r in records]
    assert len(records) == 8 and statuses.count("skipped") >= len(done) - 1
    assert len(list((out / "TINY-0001").glob("p*.png"))) == 8
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]


def test_an_output_folder_that_is_a_file_is_refused_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("ray", reason="Ray is the batch extra: pip install 'lfd[batch]'")
    write_picture(tmp_path / "a.png", 1)
    (tmp_path / "out").write_text("not a folder")
    status = main(["batch", "convert", str(tmp_path / "a.png"), "--profile", "lkg-go",
                   "--out", str(tmp_path / "out")])  # fmt: skip
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "out" in err
    assert (tmp_path / "out").read_text() == "not a folder"


def test_a_cluster_address_where_nothing_listens_fails_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("ray", reason="Ray is the batch extra: pip install 'lfd[batch]'")
    import socket

    with socket.socket() as probe:  # a port that was free a moment ago: nothing listens
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    write_picture(tmp_path / "a.png", 1)
    started = time.monotonic()
    status = main(["batch", "convert", str(tmp_path / "a.png"), "--profile", "lkg-go",
                   "--out", str(tmp_path / "out"), "--address", f"127.0.0.1:{port}"])  # fmt: skip
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1
    assert "cannot reach the Ray cluster" in err and time.monotonic() - started < 30
