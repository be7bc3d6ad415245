"""Batch conversion on a real local Ray: outputs, failures, reruns, manifests, S3, videos."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from lfd.cli import main
from lfd.errors import InputError
from tests.lfd.batch.helpers import write_picture


def _batch(inputs: list[str], profiles: list[Path], out: str | Path, **options: object):
    from lfd.batch import batch_convert

    return batch_convert(inputs, [str(p) for p in profiles], str(out), **options)


def _report(out: Path) -> dict[str, dict]:
    lines = (out / "batch-report.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in lines]
    return {Path(r["source"]).name: r for r in records}


def test_good_and_corrupt_items_equal_lfd_convert_per_profile(
    ray_session: object, tmp_path: Path, profiles: list[Path]
) -> None:
    inputs = tmp_path / "in"
    inputs.mkdir()
    write_picture(inputs / "a.png", 1)
    write_picture(inputs / "b.png", 2, (70, 50))
    (inputs / "corrupt.png").write_bytes(b"\x89PNG\r\n\x1a\n" + os.urandom(64))
    (inputs / "empty.jpg").write_bytes(b"")
    out = tmp_path / "out"

    result = _batch([str(inputs)], profiles, out, workers=2)

    assert result.exit_status == 1
    assert (result.count("converted"), result.count("failed")) == (2, 2)
    report = _report(out)
    assert report["corrupt.png"]["stage"] == "convert"
    assert "not a readable image" in report["corrupt.png"]["reason"]
    assert report["empty.jpg"] == {**report["empty.jpg"], "stage": "read", "status": "failed"}
    assert "\n" not in report["empty.jpg"]["reason"]
    # Two rigs: one quilt each; one panel per profile; each byte-identical to `lfd convert`.
    outputs = report["a.png"]["outputs"]
    assert sorted(outputs) == ["panel:TINY-0001", "panel:TINY-0002", "panel:TINY-WIDE", "quilt",
                               "quilt:1"]  # fmt: skip
    for profile in profiles:
        panel, quilt = tmp_path / f"{profile.stem}.png", tmp_path / "q" / f"{profile.stem}.png"
        status = main(["convert", str(inputs / "a.png"), "--profile", str(profile), "-o",
                       str(panel), "--quilt", str(quilt)])  # fmt: skip
        assert status == 0
        assert Path(outputs[f"panel:{profile.stem}"]).read_bytes() == panel.read_bytes()
        made_quilt = next((tmp_path / "q").glob(f"{profile.stem}_qs*.png"))
        batch_quilts = [Path(outputs[k]) for k in ("quilt", "quilt:1")]
        assert made_quilt.read_bytes() in [q.read_bytes() for q in batch_quilts]
    # The two units of one model differ only by their lens: the same quilt, other panels.
    assert (
        Path(outputs["panel:TINY-0001"]).read_bytes()
        != Path(outputs["panel:TINY-0002"]).read_bytes()
    )
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]


def test_a_rerun_skips_everything_and_a_changed_input_is_redone(
    ray_session: object, tmp_path: Path, profiles: list[Path]
) -> None:
    inputs = tmp_path / "in"
    inputs.mkdir()
    for seed in range(3):
        write_picture(inputs / f"p{seed}.png", seed)
    out = tmp_path / "out"
    first = _batch([str(inputs / "*.png")], profiles[:1], out)
    assert first.count("converted") == 3
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*.png")}

    again = _batch([str(inputs / "*.png")], profiles[:1], out)
    assert again.count("skipped") == 3 and again.exit_status == 0
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*.png")} == before

    write_picture(inputs / "p1.png", 99)  # new bytes: a new name, the old output stays
    third = _batch([str(inputs / "*.png")], profiles[:1], out)
    assert (third.count("skipped"), third.count("converted")) == (2, 1)
    assert len(list((out / "TINY-0001").glob("p1-*.png"))) == 2


def test_manifests_carry_depth_and_per_item_settings(
    ray_session: object, tmp_path: Path, profiles: list[Path]
) -> None:
    import numpy as np

    from conversion.imageio import write_image

    write_picture(tmp_path / "a.png", 3)
    ramp = np.tile(np.linspace(0, 65535, 80).astype(np.uint16), (60, 1))
    write_image(tmp_path / "a_depth.png", ramp)
    (tmp_path / "m.csv").write_text(
        "source,depth,depthiness,views\na.png,a_depth.png,,\na.png,,0.5,4\n"
    )
    out = tmp_path / "out"
    result = _batch([], profiles[:1], out, manifests=[str(tmp_path / "m.csv")])
    # One source twice is one item (the first row); a JSON Lines row with settings next.
    assert len(result.records) == 1 and result.count("converted") == 1
    (tmp_path / "m.jsonl").write_text(json.dumps({"source": "a.png", "depthiness": 0.5}) + "\n")
    result = _batch([str(tmp_path / "m.jsonl")], profiles[:1], out)
    assert result.count("converted") == 1  # other settings: other names, converted
    assert len(list((out / "TINY-0001").glob("a-*.png"))) == 2
    (tmp_path / "bad.csv").write_text("source,inpaint\na.png,magic\n")
    with pytest.raises(InputError, match=r"row 2: inpaint must be one of"):
        _batch([], profiles[:1], out, manifests=[str(tmp_path / "bad.csv")])


def test_an_s3_compatible_server_in_and_out(
    ray_session: object, tmp_path: Path, profiles: list[Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    reason = "moto[server] is the batch-test extra: pip install 'lfd[batch-test]'"
    boto3 = pytest.importorskip("boto3", reason=reason)
    ThreadedMotoServer = pytest.importorskip("moto.server", reason=reason).ThreadedMotoServer

    server = ThreadedMotoServer(ip_address="127.0.0.1", port=0)
    server.start()
    try:
        host, port = server.get_host_and_port()
        endpoint = f"http://{host}:{port}"
        for name, value in {"AWS_ENDPOINT_URL": endpoint, "AWS_ACCESS_KEY_ID": "test",
                            "AWS_SECRET_ACCESS_KEY": "test", "AWS_DEFAULT_REGION": "us-east-1"
                            }.items():  # fmt: skip
            monkeypatch.setenv(name, value)
        client = boto3.client("s3", endpoint_url=endpoint)
        client.create_bucket(Bucket="kiosks")
        write_picture(tmp_path / "a.png", 5)
        client.upload_file(str(tmp_path / "a.png"), "kiosks", "in/a.png")
        client.put_object(Bucket="kiosks", Key="in/broken.png", Body=b"\x89PNG\r\n\x1a\n\0")

        result = _batch(["s3://kiosks/in/"], profiles[:1], "s3://kiosks/out")
        assert (result.count("converted"), result.count("failed")) == (1, 1)
        keys = {o["Key"] for o in client.list_objects_v2(Bucket="kiosks")["Contents"]}
        panel_key = result.records[0]["outputs"]["panel:TINY-0001"].removeprefix("kiosks/")
        assert panel_key in keys and "out/batch-report.jsonl" in keys
        assert not [k for k in keys if ".tmp" in k]
        local = tmp_path / "local.png"
        assert main(["convert", str(tmp_path / "a.png"), "--profile", str(profiles[0]),
                     "-o", str(local)]) == 0  # fmt: skip
        remote = client.get_object(Bucket="kiosks", Key=panel_key)["Body"].read()
        assert remote == local.read_bytes()
        rerun = _batch(["s3://kiosks/in/a.png"], profiles[:1], "s3://kiosks/out")
        assert rerun.count("skipped") == 1
    finally:
        server.stop()


def test_memory_urls_and_the_output_folder_is_never_an_input(
    ray_session: object, tmp_path: Path, profiles: list[Path]
) -> None:
    import fsspec

    write_picture(tmp_path / "a.png", 6)
    memory = fsspec.filesystem("memory")
    memory.pipe("/in/a.png", (tmp_path / "a.png").read_bytes())
    # memory:// lives in one process, so the worker sees it only when local: convert_item.
    from lfd.batch.items import collect_items
    from lfd.batch.work import convert_item
    from lfd.profiles import resolve_profile

    (item,) = collect_items(["memory://in/"])
    record = convert_item(item, [resolve_profile(str(profiles[0]))], "memory://out")
    assert record["status"] == "converted"
    assert memory.exists(record["outputs"]["panel:TINY-0001"])
    out = tmp_path / "out"
    _batch([str(tmp_path / "a.png")], profiles[:1], out)
    # A run over a folder that holds the outputs does not convert the outputs.
    result = _batch([str(tmp_path)], profiles[:1], out)
    assert [Path(r["source"]).name for r in result.records] == ["a.png"]


def test_a_video_is_one_item_on_one_worker(
    ray_session: object, tmp_path: Path, profiles: list[Path]
) -> None:
    import av
    import numpy as np

    source = tmp_path / "clip.mp4"
    with av.open(str(source), mode="w") as container:
        stream = container.add_stream("libx264", rate=25)
        stream.width, stream.height, stream.pix_fmt = 64, 48, "yuv420p"
        for index in range(6):
            picture = np.full((48, 64, 3), 40 + 30 * index, np.uint8)
            picture[10:30, 10 + index : 30 + index] = 220
            frame = av.VideoFrame.from_ndarray(picture, format="rgb24")
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    result = _batch([str(source)], profiles[:2], tmp_path / "out")
    (record,) = result.records
    assert record["status"] == "converted", record
    for kind in ("quilt", "panel:TINY-0001", "panel:TINY-0002"):
        with av.open(record["outputs"][kind]) as video:
            assert sum(1 for _ in video.decode(video=0)) == 6
