"""Temporal fill: disocclusions filled with background really seen in earlier frames.

The still converter's ``layered`` fill (:mod:`conversion.inpaint.layered`) continues the
background under each foreground edge by inpainting a band once per picture. In a video
most of that background *was visible* a few frames earlier (the object moved, or the
camera did), and inpainting it anew every frame makes it shimmer. So a **background
memory** is kept, in the current frame's coordinates:

1. **Carry.** The memory (colour, disparity, age, real-or-inpainted) is moved into the
   current frame by the background's motion, a similarity transform fitted with RANSAC
   (OpenCV ``estimateAffinePartial2D``) to the tracked flow of the farther 40 % of the
   pixels (:func:`background_motion`; the identity when most of them move less than
   half a pixel, so a static background is carried exactly). Entries older than ``window`` frames expire.
2. **Remember.** Every pixel of the current frame that is as far as or farther than what
   the memory holds there (within ``tolerance_px`` at the extreme view) is written, so
   the memory keeps the farthest surface seen: the background, once the foreground has
   moved off it. The hidden part follows the frame's change of brightness (the median
   gain on pixels seen in both), so a fade darkens it too.
3. **Fill.** The layered band (:func:`conversion.inpaint.layered.background_layer`)
   takes the memory's colour and disparity wherever the memory holds background there
   (no nearer than the band's background level); the rest keeps the layered method's
   inpainting, which is stored too (marked inpainted) and reused in the next frames
   while the region stays put, so the remaining fill does not change every frame
   either. Real content replaces inpainted content as soon as it is seen.
4. **Look ahead.** At the start of a shot (no past), :meth:`TemporalFill.prime` runs
   steps 1–2 backwards over the next frames of the look-ahead window, so background
   revealed later in the window fills the first frames too.
5. **Render.** Both layers in one numba pass (:func:`conversion.inpaint.layered.render_under`).

Public API
----------
- :class:`FillStats`, :class:`TemporalFill` (``fill(image, disparity, positions, motion)
  -> (RenderedViews, FillStats)``, ``prime(upcoming, positions)``, ``reset()``)
- :func:`background_motion` ``(tracking, inverse) -> NDArray | None``

References
----------
Layered depth images (Shade et al., SIGGRAPH 1998); background sprites accumulated over
time for DIBR hole filling: W. Sun, O. C. Au, L. Xu, Y. Li, W. Hu, "Novel temporal
domain hole filling based on background modeling for view synthesis", ICIP 2012;
K. Muddala, M. Sjöström, R. Olsson, "Spatio-temporal consistent depth-image-based
rendering using layered depth image and inpainting", EURASIP JIVP 2016:9.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError

if TYPE_CHECKING:
    from conversion.render import RenderedViews
    from conversion.video.temporal_depth import Tracking

__all__ = ["FillStats", "TemporalFill", "background_motion"]

#: Frames a remembered pixel survives without being seen again.
DEFAULT_WINDOW = 30

#: Fraction of the pixels (the farthest) whose flow defines the background motion.
BACKGROUND_FRACTION = 0.4

#: Background flow below this (px) is standing still.
STILL_FLOW_PX = 0.5

#: A fitted background motion that moves no pixel more than this (px) is the identity.
STILL_PX = 0.05


def background_motion(
    tracking: Tracking, inverse: NDArray[np.float32], *, samples: int = 3000
) -> NDArray[np.float64] | None:
    """The background's motion from the current frame back to the previous one.

    Parameters
    ----------
    tracking
        Flow from the current frame to the previous one, and its trusted pixels.
    inverse
        ``(H, W)`` inverse depth of the current frame (larger = nearer).
    samples
        Tracked background pixels used at most.

    Returns
    -------
    NDArray[np.float64] or None
        ``(2, 3)`` similarity ``A`` with ``previous = A·[x, y, 1]``; the identity for a
        still background; None when it cannot be fitted (too few tracked pixels).
    """
    identity = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    if tracking.static:
        return identity
    finite = np.isfinite(inverse)
    if not finite.any():
        return None
    far = inverse <= np.percentile(inverse[finite], 100 * BACKGROUND_FRACTION)
    ys, xs = np.nonzero(far & finite & tracking.trusted)
    if ys.size < 16:
        return None
    if ys.size > samples:
        pick = np.linspace(0, ys.size - 1, samples).astype(np.intp)
        ys, xs = ys[pick], xs[pick]
    flow = tracking.backward[ys, xs]
    if float(np.mean(np.abs(flow).max(axis=1) < STILL_FLOW_PX)) >= 0.5:
        # Most of the background stands still: a still camera (the common case), carried
        # exactly instead of resampled by a fitted near-identity.
        return identity
    source = np.stack([xs, ys], axis=1).astype(np.float32)
    target = source + flow
    matrix, _ = cv2.estimateAffinePartial2D(
        source, target, method=cv2.RANSAC, ransacReprojThreshold=1.0
    )
    if matrix is None:
        return None
    height, width = inverse.shape
    corners = np.array([[0, 0, 1], [width, 0, 1], [0, height, 1], [width, height, 1]], float)
    moved = corners @ matrix.T - corners[:, :2]
    if float(np.abs(moved).max()) < STILL_PX:
        return identity
    return matrix


@dataclass(frozen=True, slots=True)
class FillStats:
    """What one frame's fill drew on.

    Attributes
    ----------
    band
        Background-band pixels of the source view.
    from_memory_real
        Band pixels filled with background seen in earlier frames.
    from_memory_inpainted
        Band pixels that reuse an earlier frame's inpainting.
    inpainted
        Band pixels inpainted in this frame.
    """

    band: int
    from_memory_real: int
    from_memory_inpainted: int
    inpainted: int


class TemporalFill:
    """Streaming background memory and the two-layer render that uses it.

    Parameters
    ----------
    window
        Frames a remembered pixel survives unseen.
    tolerance_px
        Disparity tolerance, in pixels of shift at the extreme view, for "as far as".
    edge_px, inner, margin, radius
        The layered band and its inpainting (:func:`conversion.inpaint.layered.background_layer`).
    gap
        The renderer's joining threshold, pixels.
    memory
        False: no background memory, every frame filled on its own (the still ``layered``
        fill). For guessed depth (the heuristic): its far/near labels flip from frame to
        frame, so the memory keeps stale content as "background" and the fill changes
        more than a per-frame one (bigbuckbunny, outer views: warp error 1.274 with the
        memory, 1.172 without, per-frame conversion 1.733; ×10⁻³).
    """

    def __init__(
        self,
        *,
        window: int = DEFAULT_WINDOW,
        tolerance_px: float = 1.0,
        edge_px: float = 2.0,
        inner: str = "telea",
        margin: int = 2,
        radius: float = 3.0,
        gap: float = 1.0,
        memory: bool = True,
    ) -> None:
        if window < 1 or not (tolerance_px > 0 and math.isfinite(tolerance_px)):
            raise InputError("the fill window must be ≥ 1 frame and the tolerance positive")
        self.window = int(window)
        self.tolerance_px = float(tolerance_px)
        self.edge_px = float(edge_px)
        self.inner = inner
        self.margin = int(margin)
        self.radius = float(radius)
        self.gap = float(gap)
        self.memory = bool(memory)
        self.reset()

    def reset(self) -> None:
        """Forget the memory (at a scene cut)."""
        self._primed = False
        self._colour: NDArray[np.uint8] | None = None
        self._disparity: NDArray[np.float32] | None = None
        self._age: NDArray[np.int32] | None = None
        self._real: NDArray[np.bool_] | None = None

    def _carry(self, motion: NDArray[np.float64] | None, shape: tuple[int, int]) -> None:
        if self._colour is None or self._colour.shape[:2] != shape or motion is None:
            self.reset()
            return
        assert self._disparity is not None and self._age is not None and self._real is not None
        if not np.array_equal(motion, np.eye(2, 3)):
            height, width = shape
            flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
            self._colour = cv2.warpAffine(self._colour, motion, (width, height), flags=flags)
            nearest = cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP
            self._disparity = cv2.warpAffine(
                self._disparity, motion, (width, height), flags=nearest, borderValue=np.nan
            )
            self._age = cv2.warpAffine(
                self._age, motion, (width, height), flags=nearest, borderValue=self.window + 1
            )
            self._real = cv2.warpAffine(
                self._real.astype(np.uint8), motion, (width, height), flags=nearest
            ).astype(bool)
        self._age = self._age + 1
        expired = self._age > self.window
        self._disparity[expired] = np.nan

    def _remember(self, image: NDArray[np.uint8], d: NDArray[np.float32], tolerance: float) -> None:
        """Write the pixels as far as or farther than the memory holds (step 2)."""
        if self._colour is None:
            self._colour = image.copy()
            self._disparity = d.copy()
            self._age = np.zeros(d.shape, np.int32)
            self._real = np.ones(d.shape, bool)
            return
        assert self._disparity is not None and self._age is not None and self._real is not None
        with np.errstate(invalid="ignore"):
            seen = ~np.isfinite(self._disparity) | (d <= self._disparity + tolerance)
        self._follow_exposure(image, seen)
        self._colour[seen] = image[seen]
        self._disparity[seen] = d[seen]
        self._age[seen] = 0
        self._real[seen] = True

    def prime(
        self,
        upcoming: Sequence[
            tuple[NDArray[np.uint8], NDArray[np.float32], NDArray[np.float64] | None]
        ],
        positions: NDArray[np.float64],
    ) -> None:
        """Start a shot with the background seen in its next frames (the look-ahead).

        The memory is run backwards from the last frame given to the first, carried by
        the inverse of each frame's background motion, so the first frames of a shot
        (which have no past) are filled with background that is revealed later.

        Parameters
        ----------
        upcoming
            ``(image, disparity, motion)`` of the shot's frames ``t, t+1, …`` in order;
            ``motion`` maps a frame to the one before (:func:`background_motion`; the first
            frame's is unused; None stops the window there).
        positions
            The views' camera positions (for the disparity tolerance).
        """
        self.reset()
        max_position = float(np.max(np.abs(np.asarray(positions, dtype=np.float64))))
        if not upcoming or max_position == 0 or not self.memory:
            return
        end = len(upcoming)
        for k in range(1, len(upcoming)):
            if upcoming[k][2] is None:
                end = k
                break
        tolerance = self.tolerance_px / max_position
        for k in range(end - 1, -1, -1):
            image, d, _ = upcoming[k]
            if k < end - 1:
                following = upcoming[k + 1][2]
                assert following is not None
                self._carry(cv2.invertAffineTransform(following), d.shape)
            self._remember(image, np.ascontiguousarray(d, dtype=np.float32), tolerance)
        self._primed = True

    def _follow_exposure(self, image: NDArray[np.uint8], seen: NDArray[np.bool_]) -> None:
        """Scale the hidden memory by the frame's change of brightness (fades).

        The gain is the median ratio of the current frame to the memory on pixels seen in
        both with some light (luma sum > 48); the hidden pixels are then scaled by it, so a
        fade to black does not leave remembered background glowing behind the foreground.
        """
        assert self._colour is not None and self._disparity is not None
        known = seen & np.isfinite(self._disparity)
        known[1::2] = False  # every other row and column: the median needs no more
        known[:, 1::2] = False
        before = self._colour[known].astype(np.float32).sum(axis=1)
        after = image[known].astype(np.float32).sum(axis=1)
        lit = before > 48
        if int(lit.sum()) < 16:
            gain = 0.0 if float(after.mean() if after.size else 0.0) < 16 else 1.0
        else:
            gain = float(np.median(after[lit] / before[lit]))
        if abs(gain - 1.0) > 0.02:
            hidden = ~seen
            scaled = self._colour[hidden].astype(np.float32) * gain
            self._colour[hidden] = np.clip(scaled + 0.5, 0, 255).astype(np.uint8)

    def fill(
        self,
        image: NDArray[np.uint8],
        disparity: NDArray[np.float32],
        positions: NDArray[np.float64],
        motion: NDArray[np.float64] | None,
    ) -> tuple[RenderedViews, FillStats]:
        """Render the views of the current frame with the memory under the foreground.

        Parameters
        ----------
        image
            ``(H, W, 3)`` uint8 source view.
        disparity
            ``(H, W)`` finite disparity per unit of position.
        positions
            ``(N,)`` camera positions.
        motion
            :func:`background_motion` from the previous frame (None: start afresh, as at
            a cut).

        Returns
        -------
        tuple
            The views (``holes`` as :func:`conversion.render.render_views` gives them)
            and :class:`FillStats`.
        """
        from conversion.inpaint.layered import BackgroundLayer, background_layer, render_under

        d = np.ascontiguousarray(disparity, dtype=np.float32)
        where = np.ascontiguousarray(np.atleast_1d(positions), dtype=np.float64)
        if d.shape != image.shape[:2] or not np.all(np.isfinite(d)):
            raise InputError("disparity must be finite and the size of the image")
        max_position = float(np.max(np.abs(where)))
        if max_position == 0:
            raise InputError("the views need at least one position off the centre")
        if not self.memory:
            layer = background_layer(
                image, d, max_position, edge_px=self.edge_px, inner=self.inner,
                margin=self.margin, radius=self.radius,
            )  # fmt: skip
            band = int(layer.band.sum())
            rendered = render_under(image, d, where, layer, gap=self.gap)
            return rendered, FillStats(band, 0, 0, band)
        shape = (d.shape[0], d.shape[1])
        if motion is None and self._primed:
            motion = np.eye(2, 3)  # the memory is this frame's already (prime)
        self._primed = False
        self._carry(motion, shape)
        self._remember(image, d, self.tolerance_px / max_position)
        assert self._disparity is not None and self._age is not None and self._real is not None
        layer = background_layer(
            image,
            d,
            max_position,
            edge_px=self.edge_px,
            inner=self.inner,
            margin=self.margin,
            radius=self.radius,
        )
        band = layer.band
        level = layer.disparity
        with np.errstate(invalid="ignore"):
            usable = band & (self._disparity <= level + 0.5 * self.edge_px / max_position)
        colour = layer.colour
        back_disparity = layer.disparity
        if usable.any():
            colour = colour.copy()
            back_disparity = back_disparity.copy()
            colour[usable] = self._colour[usable]
            back_disparity[usable] = self._disparity[usable]
        fresh = band & ~usable
        # The inpainting of this frame is remembered (as inpainted) for the next ones.
        self._colour[fresh] = colour[fresh]
        self._disparity[fresh] = level[fresh]
        self._age[fresh] = 0
        self._real[fresh] = False
        stats = FillStats(
            band=int(band.sum()),
            from_memory_real=int((usable & self._real).sum()),
            from_memory_inpainted=int((usable & ~self._real).sum()),
            inpainted=int(fresh.sum()),
        )
        rendered = render_under(
            image, d, where, BackgroundLayer(colour, back_disparity, band), gap=self.gap
        )
        return rendered, stats
