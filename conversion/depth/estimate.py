"""What every depth backend returns: :class:`DepthEstimate`.

A depth backend turns an RGB image into a per-pixel depth cue for the renderer. The
renderer only needs *relative inverse depth* (disparity up to an unknown scale and
shift): it normalises the values to its own ``[Znear, Znear + Zmax]`` range anyway
(EYE3 eq. 1-3), so the absolute scale a model may or may not know is thrown away.
Depth Anything V2 outputs exactly that ("affine-invariant inverse depth": the
authors say its output "is disparity", DA-V2 issues #40, #198, #213), and so do
MiDaS/DPT.

This module imports nothing heavy (not even numpy) until a :class:`DepthEstimate`
is built, so a backend registry can import it eagerly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from lfd.errors import InputError

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

__all__ = ["DepthEstimate", "DepthKind"]

DepthKind = Literal["inverse", "metric", "disparity"]
"""Depth conventions (see :mod:`conversion.inputs`): relative inverse depth (larger =
nearer; what models return), metric depth (scene units), disparity (pixels per view step)."""

_KINDS = ("inverse", "metric", "disparity")


@dataclass(frozen=True, eq=False)
class DepthEstimate:
    """A depth map estimated (or read) for one image.

    Attributes
    ----------
    values : NDArray[np.float32], shape (H, W)
        The depth cue in the convention ``kind``; for ``"inverse"`` (what models give)
        relative inverse depth, unitless, larger = nearer, affine-invariant (only the order
        and the ratios of differences mean something). NaN where ``valid`` is False.
    kind : {"inverse", "metric", "disparity"}
        The convention of ``values``.
    valid : NDArray[np.bool_], shape (H, W)
        True where ``values`` is a real estimate; False where the backend had none
        (the renderer fills those from their surroundings).
    backend : str
        Registry name of the backend that made it (``"depth-anything-v2"``, ...).
    is_guess : bool
        True when the depth is neither a measurement nor a model's estimate (``heuristic``).
    warnings : tuple of str
        One-line notes for the user (a guess, a resize, filled holes, a non-commercial model).
    note : str
        Human-readable provenance: model id, licence, input size.

    Raises
    ------
    InputError
        If the arrays do not have the shapes and dtypes above, or ``kind`` is unknown.
    """

    values: NDArray[np.float32]
    kind: DepthKind
    valid: NDArray[np.bool_]
    backend: str
    is_guess: bool = False
    warnings: tuple[str, ...] = ()
    note: str = ""

    def __post_init__(self) -> None:
        import numpy as np

        values, valid = self.values, self.valid
        if not isinstance(values, np.ndarray) or values.ndim != 2 or values.dtype != np.float32:
            raise InputError(
                "DepthEstimate.values must be a float32 array of shape (H, W), got "
                f"{_describe(values)}"
            )
        if not isinstance(valid, np.ndarray) or valid.dtype != np.bool_:
            raise InputError(f"DepthEstimate.valid must be a bool array, got {_describe(valid)}")
        if valid.shape != values.shape:
            raise InputError(
                f"DepthEstimate.valid has shape {valid.shape}, values has {values.shape}"
            )
        if self.kind not in _KINDS:
            raise InputError(
                f"DepthEstimate.kind must be one of {', '.join(_KINDS)}, got {self.kind!r}"
            )

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` of the depth map, in pixels."""
        height, width = self.values.shape
        return int(height), int(width)


def _describe(array: object) -> str:
    shape = getattr(array, "shape", None)
    dtype = getattr(array, "dtype", None)
    if shape is None:
        return type(array).__name__
    return f"{dtype} array of shape {tuple(shape)}"
