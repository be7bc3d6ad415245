"""The model weights lfd can use: a registry, what is installed, and an explicit fetch.

Conversion never downloads anything (every loader passes ``local_files_only=True``);
weights arrive only through :func:`fetch_model` (``lfd models fetch NAME``), which puts
them into the standard Hugging Face cache through huggingface_hub, so every tool that
reads that cache (transformers, ``hf``) finds them, and lfd's loaders find them there.

Rules of a fetch:

- **Safetensors only.** A registry entry naming a pickle format (``.bin``, ``.pt``,
  ``.pth``, ``.ckpt``, ``.pkl``) is refused when the registry is built.
- **Licence first.** Weights whose licence forbids commercial use (Depth Anything V2
  Base and Large: CC-BY-NC-4.0) are fetched only with ``accept_license=True``
  (``--accept-license``).
- **Checksums verified.** Each file is hashed after the download: against the sha256
  pinned here where known, else against the Hub's own content hash of that revision
  (the ``X-Linked-Etag`` of an LFS file is its sha256; the ETag of a small file is its
  git blob id, ``sha1("blob {size}\\0" + bytes)``). A mismatch removes the file and is
  an :class:`~lfd.errors.InputError`.
- **Resumable.** An interrupted download stays as ``blobs/<etag>.lfd-partial`` and the
  next fetch continues it with an HTTP ``Range`` request (huggingface_hub's own
  download discards partial files, so lfd writes the cache layout itself: blobs named by
  their ETag, snapshot symlinks, ``refs/<branch>``).
- ``$HF_ENDPOINT`` picks the server (a mirror, or the test's local server).

Public API
----------
- :class:`ModelFile`, :class:`ModelSpec`, :data:`MODELS`, :data:`DEFAULT_MODEL`
- :func:`get_model` ``(name) -> ModelSpec`` (the dispatcher: unknown names list the valid ones)
- :class:`InstalledModel`, :func:`installed_model` ``(spec, *, cache_dir=None, verify=False)``
- :func:`fetch_model` ``(spec, *, accept_license=False, cache_dir=None, endpoint=None) -> Path``
- :func:`fetch_command` ``(name) -> str``: the exact command line that fetches a model

References
----------
Depth Anything V2 (Yang et al., NeurIPS 2024), model cards and licences at
``huggingface.co/depth-anything``: Small is Apache-2.0, Base/Large CC-BY-NC-4.0. The
pinned Small revision and sha256 are those of the Hub's ``model.safetensors`` at commit
``5426e4f0…`` (99 173 660 bytes). huggingface_hub "Manage the cache" for the cache layout.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lfd.errors import BackendUnavailableError, InputError, TransportError

__all__ = [
    "DEFAULT_MODEL",
    "MODELS",
    "InstalledModel",
    "ModelFile",
    "ModelSpec",
    "fetch_command",
    "fetch_model",
    "get_model",
    "installed_model",
]

#: File endings of pickle-based weight formats, which can run code when loaded.
PICKLE_SUFFIXES = (".bin", ".pt", ".pth", ".ckpt", ".pkl", ".pickle")

_SHA256 = re.compile(r"^[0-9a-f]{64}$")
_SHA1 = re.compile(r"^[0-9a-f]{40}$")
_HASH_CHUNK = 1 << 20


@dataclass(frozen=True, slots=True)
class ModelFile:
    """One file of a model repository.

    Attributes
    ----------
    path
        Path inside the repository (``"model.safetensors"``).
    sha256
        Hex sha256 of the file at the pinned revision, or None: then the Hub's own hash
        of that revision is checked.
    size
        Bytes, or None when unknown.
    """

    path: str
    sha256: str | None = None
    size: int | None = None


@dataclass(frozen=True, slots=True)
class ModelSpec:
    """A model lfd knows how to use, and where its weights come from.

    Attributes
    ----------
    name
        lfd's name for it (``lfd models fetch NAME``).
    repo_id
        Hugging Face Hub repository.
    revision
        A commit id (pinned, with checksums) or a branch name.
    files
        The files a loader needs; weights in safetensors only.
    licence
        SPDX id of the weights' licence.
    commercial_use
        Whether the licence allows commercial use.
    purpose
        What lfd uses it for (one line).
    """

    name: str
    repo_id: str
    revision: str
    files: tuple[ModelFile, ...]
    licence: str
    commercial_use: bool
    purpose: str

    def __post_init__(self) -> None:
        for item in self.files:
            if item.path.lower().endswith(PICKLE_SUFFIXES):
                raise InputError(
                    f"model {self.name}: {item.path} is a pickle format; lfd loads safetensors only"
                )
            if item.sha256 is not None and not _SHA256.match(item.sha256):
                raise InputError(f"model {self.name}: {item.path}: sha256 is not 64 hex digits")

    @property
    def total_size(self) -> int | None:
        """Bytes of all files, or None when a size is unknown."""
        sizes = [item.size for item in self.files]
        return None if any(s is None for s in sizes) else sum(s for s in sizes if s is not None)


_DA_SMALL_REVISION = "5426e4f0f36572d16453bbda7a8389317b1bef99"

MODELS: dict[str, ModelSpec] = {
    spec.name: spec
    for spec in (
        ModelSpec(
            name="depth-anything-v2-small",
            repo_id="depth-anything/Depth-Anything-V2-Small-hf",
            revision=_DA_SMALL_REVISION,
            files=(
                ModelFile(
                    "config.json",
                    "c56698d3643dde1f83ea2212759e6b31a22b8f827246a36dd007ee8a22b3ff75",
                    950,
                ),
                ModelFile(
                    "preprocessor_config.json",
                    "d41175c0d889477ca8fc67191e540faef14baf6275157b3fdecf78469e6bbf84",
                    775,
                ),
                ModelFile(
                    "model.safetensors",
                    "3152477ce0d8d6978d76b995120de97cb5b928701fd0f817769f59e249a16b70",
                    99_173_660,
                ),
            ),
            licence="Apache-2.0",
            commercial_use=True,
            purpose="monocular depth for lfd convert (24.8 M parameters)",
        ),
        ModelSpec(
            name="depth-anything-v2-base",
            repo_id="depth-anything/Depth-Anything-V2-Base-hf",
            revision="main",
            files=(
                ModelFile("config.json"),
                ModelFile("preprocessor_config.json"),
                ModelFile("model.safetensors"),
            ),
            licence="CC-BY-NC-4.0",
            commercial_use=False,
            purpose="monocular depth, finer than Small (97.5 M parameters; non-commercial)",
        ),
        ModelSpec(
            name="depth-anything-v2-large",
            repo_id="depth-anything/Depth-Anything-V2-Large-hf",
            revision="main",
            files=(
                ModelFile("config.json"),
                ModelFile("preprocessor_config.json"),
                ModelFile("model.safetensors"),
            ),
            licence="CC-BY-NC-4.0",
            commercial_use=False,
            purpose="monocular depth, finest (335.3 M parameters; non-commercial)",
        ),
    )
}

#: What ``lfd models fetch`` gets without a name: permissive licence, small download.
DEFAULT_MODEL = "depth-anything-v2-small"


def get_model(name: str, registry: Mapping[str, ModelSpec] | None = None) -> ModelSpec:
    """The registry entry of a model.

    Raises
    ------
    InputError
        Unknown name (the message lists the known ones).
    """
    table = MODELS if registry is None else registry
    spec = table.get(name)
    if spec is None:
        raise InputError(f"unknown model {name!r} (known: {', '.join(table)})")
    return spec


def fetch_command(name: str = DEFAULT_MODEL) -> str:
    """The exact command line that fetches a model (for notes and hints)."""
    spec = MODELS.get(name)
    flag = " --accept-license" if spec is not None and not spec.commercial_use else ""
    return f"lfd models fetch {name}{flag}"


def _cache_dir(cache_dir: str | os.PathLike[str] | None) -> Path:
    if cache_dir is not None:
        return Path(cache_dir)
    from conversion.depth.depth_anything import hf_hub_cache_dir

    return hf_hub_cache_dir()


def _snapshot_dir(spec: ModelSpec, cache: Path) -> Path | None:
    """The snapshot folder of the spec's revision in the cache, if any."""
    repo_dir = cache / ("models--" + spec.repo_id.replace("/", "--"))
    revision = spec.revision
    if not _SHA1.match(revision):
        try:
            revision = (repo_dir / "refs" / revision).read_text(encoding="utf-8").strip()
        except OSError:
            return None
    folder = repo_dir / "snapshots" / revision
    return folder if folder.is_dir() else None


def _sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as stream:
        while chunk := stream.read(_HASH_CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


def _git_blob_sha1_of(path: Path) -> str:
    digest = hashlib.sha1(usedforsecurity=False)
    digest.update(f"blob {path.stat().st_size}\0".encode())
    with path.open("rb") as stream:
        while chunk := stream.read(_HASH_CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


@dataclass(frozen=True, slots=True)
class InstalledModel:
    """What of a model is on this machine.

    Attributes
    ----------
    spec
        The registry entry.
    path
        The snapshot folder in the cache, or None.
    missing
        Files of the spec absent there.
    corrupt
        Files whose sha256 differs from the pinned one (only with ``verify=True``;
        a size differing from the pinned one always counts).
    """

    spec: ModelSpec
    path: Path | None
    missing: tuple[str, ...]
    corrupt: tuple[str, ...]

    @property
    def state(self) -> str:
        """``"installed"``, ``"partial"``, ``"corrupt"`` or ``"absent"``."""
        if self.path is None or len(self.missing) == len(self.spec.files):
            return "absent"
        if self.corrupt:
            return "corrupt"
        return "partial" if self.missing else "installed"


def installed_model(
    spec: ModelSpec, *, cache_dir: str | os.PathLike[str] | None = None, verify: bool = False
) -> InstalledModel:
    """Look a model up in the Hugging Face cache; never touches the network.

    Parameters
    ----------
    spec
        The registry entry.
    cache_dir
        The Hub cache; huggingface_hub's default (``$HF_HUB_CACHE``, ``$HF_HOME/hub``,
        ``~/.cache/huggingface/hub``) when None.
    verify
        Also hash every file against its pinned sha256 (reads the whole model).
    """
    folder = _snapshot_dir(spec, _cache_dir(cache_dir))
    if folder is None:
        return InstalledModel(spec, None, tuple(f.path for f in spec.files), ())
    missing: list[str] = []
    corrupt: list[str] = []
    for item in spec.files:
        path = folder / item.path
        if not path.is_file():
            missing.append(item.path)
        else:
            wrong_size = item.size is not None and path.stat().st_size != item.size
            if wrong_size or (verify and item.sha256 and _sha256_of(path) != item.sha256):
                corrupt.append(item.path)
    return InstalledModel(spec, folder, tuple(missing), tuple(corrupt))


def _remove_download(path: Path) -> None:
    """Remove a cached file: the snapshot link and the blob it points at."""
    blob = path.resolve()
    for victim in (path, blob):
        victim.unlink(missing_ok=True)


def _check_file(path: Path, item: ModelFile, hub_etag: str | None, spec: ModelSpec) -> None:
    """Verify one downloaded file; remove it and raise when it does not match."""
    if item.sha256 is not None:
        expected, actual, kind = item.sha256, _sha256_of(path), "sha256"
    elif hub_etag is not None and _SHA256.match(hub_etag):
        expected, actual, kind = hub_etag, _sha256_of(path), "sha256 (from the Hub)"
    elif hub_etag is not None and _SHA1.match(hub_etag):
        expected, actual, kind = hub_etag, _git_blob_sha1_of(path), "git blob id (from the Hub)"
    else:
        _remove_download(path)
        raise InputError(
            f"model {spec.name}: {item.path}: the server gave no content hash to verify "
            "against; the file was removed"
        )
    if actual != expected:
        _remove_download(path)
        raise InputError(
            f"model {spec.name}: {item.path}: {kind} mismatch (expected {expected[:16]}…, "
            f"got {actual[:16]}…); the download was removed, fetch again"
        )


def fetch_model(
    spec: ModelSpec,
    *,
    accept_license: bool = False,
    cache_dir: str | os.PathLike[str] | None = None,
    endpoint: str | None = None,
    timeout: float = 30.0,
) -> Path:
    """Download a model's files into the Hugging Face cache and verify them.

    Parameters
    ----------
    spec
        The registry entry (:func:`get_model`).
    accept_license
        Required for weights whose licence forbids commercial use.
    cache_dir
        The Hub cache; huggingface_hub's default when None.
    endpoint
        The Hub server; ``$HF_ENDPOINT``, else ``https://huggingface.co``.
    timeout
        Seconds to wait for the server's metadata of each file.

    Returns
    -------
    Path
        The snapshot folder holding every file.

    Raises
    ------
    InputError
        A non-commercial licence not accepted, a checksum mismatch (the file is removed).
    TransportError
        The server cannot be reached or refuses (repository or file not found, offline
        mode): one line naming the server.
    BackendUnavailableError
        huggingface_hub is not installed.
    """
    if not spec.commercial_use and not accept_license:
        raise InputError(
            f"model {spec.name} is licensed {spec.licence} (no commercial use); "
            f"pass --accept-license to fetch it"
        )
    try:
        import huggingface_hub
        from huggingface_hub import constants
        from huggingface_hub import errors as hub_errors
    except ImportError as error:
        raise BackendUnavailableError(
            "models", hint="pip install 'lfd[ml]'", reason="huggingface_hub is not installed"
        ) from error
    server = (endpoint or os.environ.get("HF_ENDPOINT") or constants.ENDPOINT).rstrip("/")
    # Resolved now, not at huggingface_hub's import, so it is the cache lfd's loaders search.
    repo_dir = _cache_dir(cache_dir) / ("models--" + spec.repo_id.replace("/", "--"))
    snapshot: Path | None = None
    for item in spec.files:
        try:
            url = huggingface_hub.hf_hub_url(
                spec.repo_id, item.path, revision=spec.revision, endpoint=server
            )
            metadata = huggingface_hub.get_hf_file_metadata(url, timeout=timeout, endpoint=server)
            if not metadata.etag or not metadata.commit_hash:
                raise InputError(f"{server} is not a Hub server (no ETag or X-Repo-Commit)")
            snapshot = repo_dir / "snapshots" / metadata.commit_hash
            target = snapshot / item.path
            if not target.is_file():
                _download_blob(repo_dir, target, metadata, huggingface_hub)
        except (OSError, ValueError, hub_errors.HfHubHTTPError, *_http_errors()) as error:
            if isinstance(error, InputError):
                raise
            raise TransportError(
                f"cannot fetch {spec.repo_id}/{item.path}@{spec.revision[:12]} from {server}: "
                f"{_one_line(error)}",
                address=server,
            ) from error
        _check_file(target, item, metadata.etag, spec)
    assert snapshot is not None  # a spec has at least one file
    if snapshot.name != spec.revision:  # a branch: record which commit it named
        refs = repo_dir / "refs"
        refs.mkdir(parents=True, exist_ok=True)
        temporary = refs / f".{spec.revision}.lfd-tmp"
        temporary.write_text(snapshot.name, encoding="utf-8")
        temporary.replace(refs / spec.revision)
    return snapshot


def _download_blob(repo_dir: Path, target: Path, metadata: Any, huggingface_hub: Any) -> None:
    """Download one file into the cache's blob store and link it from the snapshot.

    The partial download persists as ``blobs/<etag>.lfd-partial`` (appended chunk by
    chunk), so a fetch that was killed or lost its connection continues with an HTTP
    ``Range`` request next time. Layout as huggingface_hub's ("Manage the cache").
    """
    from huggingface_hub.file_download import http_get
    from huggingface_hub.utils import build_hf_headers

    blobs = repo_dir / "blobs"
    blobs.mkdir(parents=True, exist_ok=True)
    blob = blobs / metadata.etag
    if not blob.is_file():
        partial = blobs / f"{metadata.etag}.lfd-partial"
        done = partial.stat().st_size if partial.is_file() else 0
        if metadata.size is not None and done > metadata.size:
            partial.unlink()
            done = 0
        headers = build_hf_headers()
        headers["Accept-Encoding"] = "identity"
        with partial.open("ab") as stream:
            http_get(
                metadata.location,
                stream,
                resume_size=done,
                headers=headers,
                expected_size=metadata.size,
                displayed_filename=target.name,
            )
        partial.replace(blob)
    target.parent.mkdir(parents=True, exist_ok=True)
    link = target.with_name(f".{target.name}.lfd-tmp")
    link.unlink(missing_ok=True)
    link.symlink_to(os.path.relpath(blob, target.parent))
    link.replace(target)


def _http_errors() -> tuple[type[BaseException], ...]:
    """The HTTP client's error base of the installed huggingface_hub (httpx, httpx2, requests)."""
    found: list[type[BaseException]] = []
    for module_name in ("httpx2", "httpx", "requests"):
        try:
            module = importlib.import_module(module_name)
        except ImportError:
            continue
        base = getattr(module, "HTTPError", None) or getattr(module, "RequestException", None)
        if isinstance(base, type) and issubclass(base, BaseException):
            found.append(base)
    return tuple(found)


def _one_line(error: BaseException) -> str:
    text = " ".join(str(error).split()) or type(error).__name__
    return f"{type(error).__name__}: {text[:200]}"
