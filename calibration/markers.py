"""Find the panel in a photo: a ChArUco board shown on the panel, and the homography.

The markers pattern is an OpenCV ChArUco board (a chessboard whose white squares hold
ArUco markers) drawn 1:1 in the middle of the panel on white. Through the lens every
view shows the same 2D image, so the board is photographed as it is drawn, with its
edges quantised to lenticules (unbiased on average along a slanted edge). Its inner
chessboard corners, found with OpenCV 5's ``cv2.aruco.CharucoDetector.detectBoard``,
give the homography camera ← panel by ``cv2.findHomography`` (USAC MAGSAC; a warped,
blurred board reproduced the true homography to 0.044 px, calibration-notes.md §6).
Corners count as inliers within :func:`corner_tolerance_px` (half a lens period at the
measured magnification, at least 1 camera px) and must fit with an RMS under twice that:
the lens quantises the board's edges by a lens period *in panel pixels*, so a fixed
camera-pixel limit failed at 2 camera px per panel px (the sweep benchmark's 1600-px
camera).

Board geometry: ``squares = (columns, rows)`` of ``square_px`` pixels with markers of
``marker_px``, drawn with its top-left corner at panel pixel ``origin_px``. The board's
chessboard corner ``(X, Y)`` (board units = panel pixels) lies at panel coordinate
``origin + (X, Y) − 0.5`` (pixel centres at integers).

Public API
----------
- :class:`BoardSpec` ``(squares, square_px, marker_px, origin_px, dictionary)``:
  ``for_panel(width, height, lens_period_px)``, ``to_dict``/``from_dict``
- :func:`render_markers` ``(spec, width, height) -> (H, W) uint8``
- :class:`PanelLocation`; :func:`locate_panel` ``(image, spec, ..., lens_period_px) -> PanelLocation``
- :func:`corner_tolerance_px` ``(scale, lens_period_px) -> camera px``

References
----------
OpenCV 5.1 ``objdetect/aruco`` (``CharucoBoard``, ``CharucoDetector``,
``Board.matchImagePoints``); calibration-notes.md §6.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from lfd.errors import CalibrationError

__all__ = ["BoardSpec", "PanelLocation", "corner_tolerance_px", "locate_panel", "render_markers"]

#: The ArUco dictionary of the boards lfd draws (250 markers: boards up to 500 squares).
DEFAULT_DICTIONARY = "DICT_5X5_250"

#: Fewest corners for a homography worth having, and the share of the board they must span.
MIN_CORNERS = 12
MIN_SPAN = 0.5


@dataclass(frozen=True, slots=True)
class BoardSpec:
    """Where and how the ChArUco board is drawn on the panel (pixels)."""

    squares: tuple[int, int]
    square_px: int
    marker_px: int
    origin_px: tuple[int, int]
    dictionary: str = DEFAULT_DICTIONARY

    @classmethod
    def for_panel(cls, width: int, height: int, lens_period_px: float) -> BoardSpec:
        """A board filling the panel, squares ≥ 25 lens periods and ≥ 1/9 of the short side.

        Marker modules (7 per marker for 5×5 markers at 0.7 of the square) are then
        ≥ 2.5 lens periods wide, so the lens's quantisation of their edges stays well
        under a module.
        """
        square = max(round(25 * lens_period_px), min(width, height) // 9, 8)
        margin = square // 2
        columns = max((width - 2 * margin) // square, 3)
        rows = max((height - 2 * margin) // square, 3)
        origin = ((width - columns * square) // 2, (height - rows * square) // 2)
        return cls((columns, rows), square, round(0.7 * square), origin)

    def board(self) -> cv2.aruco.CharucoBoard:
        """The OpenCV board object."""
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard(
            self.squares, float(self.square_px), float(self.marker_px), dictionary
        )

    def corner_positions(self) -> NDArray[np.float64]:
        """Panel coordinates of every inner chessboard corner, ``(n, 2)``, by corner id."""
        corners = np.asarray(self.board().getChessboardCorners(), dtype=np.float64)[:, :2]
        return corners + np.asarray(self.origin_px, dtype=np.float64) - 0.5

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (for the manifest)."""
        return {
            "squares": list(self.squares),
            "square_px": self.square_px,
            "marker_px": self.marker_px,
            "origin_px": list(self.origin_px),
            "dictionary": self.dictionary,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> BoardSpec:
        """Inverse of :meth:`to_dict`."""
        return cls(
            (int(data["squares"][0]), int(data["squares"][1])),
            int(data["square_px"]),
            int(data["marker_px"]),
            (int(data["origin_px"][0]), int(data["origin_px"][1])),
            str(data.get("dictionary", DEFAULT_DICTIONARY)),
        )


def render_markers(spec: BoardSpec, width: int, height: int) -> NDArray[np.uint8]:
    """The markers pattern: the board drawn 1:1 at ``origin_px`` on white, ``(H, W)`` uint8."""
    columns, rows = spec.squares
    size = (columns * spec.square_px, rows * spec.square_px)
    board = spec.board().generateImage(size, marginSize=0, borderBits=1)
    image = np.full((height, width), 255, dtype=np.uint8)
    x0, y0 = spec.origin_px
    image[y0 : y0 + size[1], x0 : x0 + size[0]] = board
    return image


@dataclass(frozen=True, slots=True)
class PanelLocation:
    """The panel found in a photo.

    Attributes
    ----------
    homography
        ``(3, 3)``: panel pixel coordinates to camera pixel coordinates.
    corners_found, corners_expected
        Chessboard corners detected and on the board.
    reprojection_rms
        RMS distance between detected corners and the homography's prediction, camera px.
    scale
        Camera pixels per panel pixel at the panel's centre (``√|det J|``).
    """

    homography: NDArray[np.float64]
    corners_found: int
    corners_expected: int
    reprojection_rms: float
    scale: float


def _grey8(image: NDArray[Any]) -> NDArray[np.uint8]:
    grey = image if image.ndim == 2 else image.mean(axis=2)
    if image.dtype == np.uint16:
        grey = grey / 257.0
    return np.clip(np.rint(grey), 0, 255).astype(np.uint8)


def corner_tolerance_px(scale: float, lens_period_px: float) -> float:
    """How far (camera px) a detected corner may sit from the homography and still count.

    The lens shows each lenticule's content over its whole width, so a board edge is
    quantised to lenticules: a corner moves by up to about half a lens period in panel
    pixels, that is ``½·period·scale`` camera pixels, growing with magnification (a
    fixed camera-pixel limit rejects good corners of a close-up or high-resolution
    camera). Never below 1 camera px (detection noise and blur at low magnification).
    """
    return max(1.0, 0.5 * lens_period_px * scale)


def locate_panel(
    image: NDArray[Any],
    spec: BoardSpec,
    *,
    width: int,
    height: int,
    name: str = "markers",
    lens_period_px: float | None = None,
) -> PanelLocation:
    """Find the board in a photo and return the panel → camera homography.

    Parameters
    ----------
    image
        The photo of the markers pattern, ``(h, w)`` or ``(h, w, 3)``, uint8 or uint16.
    spec
        The board that was shown.
    width, height
        Panel size, pixels (for the scale at its centre).
    name
        The capture's name, for messages.
    lens_period_px
        The lens period across a row, panel px: sets how far the lens's quantisation
        may move a corner (:func:`corner_tolerance_px`). Default ``square_px / 25``
        (:meth:`BoardSpec.for_panel` draws squares of at least 25 lens periods).

    Raises
    ------
    CalibrationError
        No board found, too few corners or too little of the board seen ("markers
        missing"), or corners that do not fit one homography.
    """
    board = spec.board()
    detector = cv2.aruco.CharucoDetector(board)
    corners, ids, _, marker_ids = detector.detectBoard(_grey8(image))
    expected = (spec.squares[0] - 1) * (spec.squares[1] - 1)
    found = 0 if ids is None else len(ids)
    if found == 0:
        markers = 0 if marker_ids is None else len(marker_ids)
        raise CalibrationError(
            f"no panel found in {name}: no ChArUco corners detected ({markers} markers)",
            hint="show markers.png full-screen at native resolution, get the whole panel in "
            "the frame, focus on it and avoid reflections",
        )
    object_points = spec.corner_positions()[ids.ravel()]
    image_points = corners.reshape(-1, 2).astype(np.float64)
    span = np.ptp(object_points, axis=0) / np.ptp(spec.corner_positions(), axis=0)
    if found < MIN_CORNERS or span.min() < MIN_SPAN:
        raise CalibrationError(
            f"markers missing in {name}: {found} of {expected} board corners found, "
            f"spanning {100 * span.min():.0f}% of the board",
            hint="move the camera so the whole panel is in the frame and nearer to straight "
            "on, fill more of the frame, and reduce glare",
        )
    # The inlier threshold and the RMS limit scale with the magnification (camera px per
    # panel px), measured from a first least-squares fit over every corner.
    period = lens_period_px if lens_period_px is not None else spec.square_px / 25.0
    rough, _ = cv2.findHomography(object_points, image_points, 0)
    centre = np.array([(width - 1) / 2, (height - 1) / 2])
    tolerance = corner_tolerance_px(_local_scale(rough, centre) if rough is not None else 1.0,
                                    period)  # fmt: skip
    homography, inliers = cv2.findHomography(
        object_points, image_points, cv2.USAC_MAGSAC, tolerance
    )
    if homography is None:
        raise CalibrationError(
            f"markers in {name} do not fit one plane", hint="capture the markers frame again"
        )
    keep = inliers.ravel().astype(bool)
    projected = cv2.perspectiveTransform(object_points[None], homography)[0]
    error = np.linalg.norm(projected - image_points, axis=1)
    rms = float(np.sqrt(np.mean(error[keep] ** 2)))
    limit = 2.0 * tolerance
    if keep.sum() < MIN_CORNERS or rms > limit:
        raise CalibrationError(
            f"markers in {name} do not fit one plane (rms {rms:.2f} px over {keep.sum()} "
            f"corners; limit {limit:.2f} px, corners within {tolerance:.2f} px)",
            hint="the panel must be flat and still; check for lens distortion or motion blur",
        )
    scale = _local_scale(homography, centre)
    return PanelLocation(homography / homography[2, 2], found, expected, rms, scale)


def _local_scale(homography: NDArray[np.float64], point: NDArray[np.float64]) -> float:
    """``√|det J|`` of the homography at a panel point: camera px per panel px."""
    steps = point[None, :] + np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    mapped = cv2.perspectiveTransform(steps[None], homography)[0]
    jacobian = np.column_stack([mapped[1] - mapped[0], mapped[2] - mapped[0]])
    return float(np.sqrt(abs(np.linalg.det(jacobian))))
