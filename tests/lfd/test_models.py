"""``lfd models``: list and fetch, against a Hub-compatible HTTP server on 127.0.0.1.

The server speaks the part of the Hub protocol huggingface_hub uses to download a file
(``HEAD``/``GET /{repo}/resolve/{revision}/{file}`` with ``X-Repo-Commit``, ``ETag`` /
``X-Linked-Etag`` and ``Range``), serves a tiny random Depth Anything model built here,
and can cut a transfer short (to test resuming) or serve corrupt bytes (to test the
checksum). ``HF_ENDPOINT`` points huggingface_hub at it; nothing leaves the machine.
"""

from __future__ import annotations

import hashlib
import http.server
import importlib.util
import json
import shutil
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from lfd import models
from lfd.cli import main
from lfd.errors import InputError

HAVE_ML = all(importlib.util.find_spec(name) for name in ("torch", "transformers"))
COMMIT = "a" * 40


@dataclass
class HubState:
    """What the server serves and what it saw."""

    files: dict[tuple[str, str], bytes] = field(default_factory=dict)  # (repo, path) -> bytes
    etags: dict[tuple[str, str], str] = field(default_factory=dict)
    corrupt: set[str] = field(default_factory=set)  # paths served with a flipped byte
    cut_after: dict[str, int] = field(default_factory=dict)  # path -> bytes before a drop, once
    ranges: list[tuple[str, str]] = field(default_factory=list)  # (path, Range header)
    gets: list[str] = field(default_factory=list)


def make_handler(state: HubState) -> type[http.server.BaseHTTPRequestHandler]:
    class Handler(http.server.BaseHTTPRequestHandler):
        protocol_version = "HTTP/1.1"

        def log_message(self, *args: object) -> None:  # quiet
            pass

        def _lookup(self) -> tuple[str, bytes] | None:
            parts = self.path.split("?")[0].strip("/").split("/")
            if len(parts) < 5 or parts[2] != "resolve":
                return None
            repo, path = "/".join(parts[:2]), "/".join(parts[4:])
            data = state.files.get((repo, path))
            if data is None:
                return None
            if path in state.corrupt:
                data = bytes([data[0] ^ 0xFF]) + data[1:]
            return path, data

        def _headers(self, path: str, data: bytes, status: int, body_len: int) -> None:
            repo = "/".join(self.path.strip("/").split("/")[:2])
            self.send_response(status)
            self.send_header("X-Repo-Commit", COMMIT)
            etag = state.etags[(repo, path)]
            self.send_header("ETag", f'"{etag}"')
            if len(etag) == 64:
                self.send_header("X-Linked-Etag", f'"{etag}"')
                self.send_header("X-Linked-Size", str(len(data)))
            self.send_header("Content-Length", str(body_len))
            self.send_header("Accept-Ranges", "bytes")
            self.end_headers()

        def do_HEAD(self) -> None:
            found = self._lookup()
            if found is None:
                self.send_response(404)
                self.send_header("X-Error-Code", "EntryNotFound")
                self.send_header("Content-Length", "0")
                self.end_headers()
                return
            path, data = found
            self._headers(path, data, 200, len(data))

        def do_GET(self) -> None:
            found = self._lookup()
            if found is None:
                self.send_response(404)
                self.send_header("Content-Length", "0")
                self.end_headers()
                return
            path, data = found
            state.gets.append(path)
            start = 0
            header = self.headers.get("Range")
            if header:
                state.ranges.append((path, header))
                start = int(header.removeprefix("bytes=").split("-")[0])
            body = data[start:]
            status = 206 if header else 200
            self._headers(path, data, status, len(body))
            if status == 206:
                pass  # Content-Range is optional for huggingface_hub
            cut = state.cut_after.pop(path, None)
            if cut is not None and cut < len(body):
                self.wfile.write(body[:cut])
                self.wfile.flush()
                self.close_connection = True
                self.connection.shutdown(2)
                return
            self.wfile.write(body)

    return Handler


@pytest.fixture
def hub(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Iterator[tuple[str, HubState]]:
    state = HubState()
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), make_handler(state))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    endpoint = f"http://127.0.0.1:{server.server_port}"
    monkeypatch.setenv("HF_ENDPOINT", endpoint)
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "hub-cache"))
    monkeypatch.setenv("HF_HUB_DISABLE_TELEMETRY", "1")
    monkeypatch.delenv("HF_HUB_OFFLINE", raising=False)
    monkeypatch.delenv("LFD_DEPTH_MODEL", raising=False)
    try:
        yield endpoint, state
    finally:
        server.shutdown()
        server.server_close()


def git_blob_id(data: bytes) -> str:
    return hashlib.sha1(b"blob %d\0" % len(data) + data, usedforsecurity=False).hexdigest()


def serve_folder(state: HubState, repo: str, folder: Path) -> dict[str, bytes]:
    """Serve every file of a folder; JSON as git blobs, weights as LFS (sha256 ETag)."""
    served = {}
    for file in sorted(folder.iterdir()):
        data = file.read_bytes()
        state.files[(repo, file.name)] = data
        lfs = file.suffix == ".safetensors"
        state.etags[(repo, file.name)] = (
            hashlib.sha256(data).hexdigest() if lfs else git_blob_id(data)
        )
        served[file.name] = data
    return served


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not HAVE_ML:
        pytest.skip('torch/transformers not installed (pip install "lfd[ml]")')
    from tests.conversion.test_depth_anything import save_tiny_model

    return save_tiny_model(tmp_path_factory.mktemp("tiny-da-v2"))


def spec_for(
    served: dict[str, bytes], *, pin: bool, repo: str = "test-org/tiny-da"
) -> models.ModelSpec:
    return models.ModelSpec(
        name="tiny-da",
        repo_id=repo,
        revision=COMMIT,
        files=tuple(
            models.ModelFile(
                name, hashlib.sha256(data).hexdigest() if pin else None, len(data) if pin else None
            )
            for name, data in served.items()
        ),
        licence="Apache-2.0",
        commercial_use=True,
        purpose="test",
    )


def test_registry_is_safetensors_only_and_default_is_permissive() -> None:
    default = models.get_model(models.DEFAULT_MODEL)
    assert default.commercial_use and default.licence == "Apache-2.0"
    assert any(f.path == "model.safetensors" and f.sha256 for f in default.files)
    for spec in models.MODELS.values():
        assert not any(f.path.endswith(models.PICKLE_SUFFIXES) for f in spec.files)
    with pytest.raises(InputError, match="pickle"):
        models.ModelSpec(
            "x", "o/x", "main", (models.ModelFile("pytorch_model.bin"),), "MIT", True, ""
        )
    with pytest.raises(InputError, match="known: depth-anything-v2-small"):
        models.get_model("depth-anything-v3")


@pytest.mark.skipif(not HAVE_ML, reason='torch/transformers not installed (pip install "lfd[ml]")')
def test_fetch_resumes_verifies_and_the_depth_backend_loads_it(
    hub: tuple[str, HubState], tiny_model: Path, tmp_path: Path
) -> None:
    _, state = hub
    served = serve_folder(state, "depth-anything/Depth-Anything-V2-Small-hf", tiny_model)
    weights = served["model.safetensors"]
    spec = spec_for(served, pin=False, repo="depth-anything/Depth-Anything-V2-Small-hf")
    # A fetch killed part-way leaves `<sha256>.lfd-partial` in the blobs: the next fetch
    # asks only for the rest (HTTP Range) and the result still verifies.
    digest = hashlib.sha256(weights).hexdigest()
    blobs = tmp_path / "hub-cache" / "models--depth-anything--Depth-Anything-V2-Small-hf" / "blobs"
    blobs.mkdir(parents=True)
    third = len(weights) // 3
    (blobs / f"{digest}.lfd-partial").write_bytes(weights[:third])
    # ...and a connection dropped mid-transfer is retried within the same fetch.
    state.cut_after["preprocessor_config.json"] = 50
    folder = models.fetch_model(spec)
    assert ("model.safetensors", f"bytes={third}-") in state.ranges
    assert not list(blobs.glob("*.lfd-partial"))
    for name, data in served.items():
        assert (folder / name).read_bytes() == data
    assert models.installed_model(spec, verify=True).state == "installed"

    # The depth backend finds it in the cache without the network, and it runs.
    from conversion.depth import depth_anything as da

    assert da.find_depth_anything_model() == folder
    rng = np.random.default_rng(3)
    estimate = da.estimate(rng.integers(0, 256, (30, 40, 3), dtype=np.uint8), input_size=28)
    assert estimate.values.shape == (30, 40) and np.isfinite(estimate.values).all()
    assert "Small" in estimate.note and not estimate.is_guess

    gets = len(state.gets)
    models.fetch_model(spec)  # already there and verified: nothing downloaded again
    assert len(state.gets) == gets


def test_checksum_mismatch_removes_the_file(hub: tuple[str, HubState], tmp_path: Path) -> None:
    _, state = hub
    source = tmp_path / "src"
    source.mkdir()
    (source / "config.json").write_text(json.dumps({"model_type": "depth_anything"}))
    (source / "model.safetensors").write_bytes(np.arange(4096, dtype=np.uint8).tobytes())
    served = serve_folder(state, "test-org/tiny-da", source)
    pinned = spec_for(served, pin=True)
    state.corrupt.add("model.safetensors")
    with pytest.raises(InputError, match=r"model\.safetensors: sha256 mismatch"):
        models.fetch_model(pinned)
    snapshot = tmp_path / "hub-cache" / "models--test-org--tiny-da" / "snapshots" / COMMIT
    assert not (snapshot / "model.safetensors").exists()
    assert not any(
        p.stat().st_size == 4096 for p in snapshot.parent.parent.joinpath("blobs").iterdir()
    )
    # Unpinned, the Hub's own hash is the reference: a corrupt small file fails too.
    shutil.rmtree(tmp_path / "hub-cache")
    state.corrupt = {"config.json"}
    with pytest.raises(InputError, match=r"config\.json: git blob id .*mismatch"):
        models.fetch_model(spec_for(served, pin=False))
    state.corrupt = set()
    folder = models.fetch_model(pinned)
    assert (folder / "model.safetensors").read_bytes() == served["model.safetensors"]


def test_cli_list_fetch_and_errors(
    hub: tuple[str, HubState],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    endpoint, state = hub
    source = tmp_path / "src"
    source.mkdir()
    (source / "config.json").write_text("{}")
    (source / "model.safetensors").write_bytes(b"\x01" * 1000)
    served = serve_folder(state, "test-org/tiny-da", source)
    registry = dict(models.MODELS)
    registry["tiny-da"] = spec_for(served, pin=True)
    monkeypatch.setattr(models, "MODELS", registry)
    monkeypatch.setattr("lfd.cli.models.MODELS", registry)

    assert main(["models", "list", "--json"]) == 0
    rows = {row["name"]: row for row in map(json.loads, capsys.readouterr().out.splitlines())}
    assert rows["tiny-da"]["state"] == "absent" and rows["tiny-da"]["path"] is None
    assert rows["depth-anything-v2-small"]["default"] is True
    assert rows["depth-anything-v2-large"]["commercial_use"] is False

    assert main(["models", "fetch", "tiny-da"]) == 0
    assert "verified" in capsys.readouterr().out
    assert main(["models", "list", "--verify"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("tiny-da"))
    assert "installed" in line and str(tmp_path / "hub-cache") in line

    # Non-commercial weights need --accept-license; refused before any request.
    gets = len(state.gets)
    assert main(["models", "fetch", "depth-anything-v2-large"]) == 2
    err = capsys.readouterr().err.strip()
    assert "CC-BY-NC-4.0" in err and "--accept-license" in err and "\n" not in err
    assert len(state.gets) == gets
    # Accepted, it goes to the server, which does not have it: one line naming it.
    assert main(["models", "fetch", "depth-anything-v2-large", "--accept-license"]) == 2
    err = capsys.readouterr().err.strip()
    assert endpoint in err and "\n" not in err and "Traceback" not in err
    # The real default against a server serving other bytes: the pinned hash refuses.
    state.files[("depth-anything/Depth-Anything-V2-Small-hf", "config.json")] = b"{}"
    state.etags[("depth-anything/Depth-Anything-V2-Small-hf", "config.json")] = git_blob_id(b"{}")
    assert main(["models", "fetch"]) == 2
    assert "config.json: sha256 mismatch" in capsys.readouterr().err
    assert main(["models", "fetch", "nope"]) == 2
    assert "unknown model 'nope'" in capsys.readouterr().err


def test_unreachable_server_is_one_line(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import socket

    with socket.socket() as probe:  # a port nobody listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    monkeypatch.setenv("HF_ENDPOINT", f"http://127.0.0.1:{port}")
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "c"))
    assert main(["models", "fetch"]) == 2
    err = capsys.readouterr().err.strip()
    assert f"127.0.0.1:{port}" in err and "\n" not in err


def test_heuristic_note_names_the_fetch_command() -> None:
    from conversion.depth.heuristic import GUESS_WARNING

    assert models.fetch_command() in GUESS_WARNING
