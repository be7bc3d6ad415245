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

**Lens distortion** (:mod:`calibration.distortion`). A camera lens with radial
distortion bends the board. The plain homography is kept unless the corners demand
more: homography + ``κ₁`` (and ``κ₂`` only when ``κ₁`` alone is not enough) is fitted to
the corners (``scipy.optimize.least_squares``; distortion about the photo's centre, the
radius over its half-diagonal, equation (2) there) and chosen when the plain homography
does not fit within the limits above, or when ``κ₁`` fits significantly better (F-test,
p < :data:`DISTORTION_P`) *and* moves the corners by more than :data:`DISTORTION_EFFECT`
lens periods; ``κ₂`` the same way over ``κ₁``. A model is accepted only within the same
limits, and a distortion beyond :data:`MAX_DISTORTION_SHIFT` is refused. Why the test: the
lens's quantisation of the board's edges scatters each corner by ~0.6 camera px on the
sweep benchmark's panel, so the plain homography stayed within its limits (RMS ~3 px
there) up to ``κ₁`` = 0.2, while the distortion broke the moiré fit from ±0.05; 24
corners fix ``κ₁`` to about ±0.012.

Board geometry: ``squares = (columns, rows)`` of ``square_px`` pixels with markers of
``marker_px``, drawn with its top-left corner at panel pixel ``origin_px``. The board's
chessboard corner ``(X, Y)`` (board units = panel pixels) lies at panel coordinate
``origin + (X, Y) − 0.5`` (pixel centres at integers).

Public API
----------
- :class:`BoardSpec` ``(squares, square_px, marker_px, origin_px, dictionary)``:
  ``for_panel(width, height, lens_period_px)``, ``to_dict``/``from_dict``
- :func:`render_markers` ``(spec, width, height) -> (H, W) uint8``
- :class:`PanelLocation` (``panel_to_camera(points) -> camera points``); :func:`locate_panel`
  ``(image, spec, ..., lens_period_px) -> PanelLocation``
- :func:`corner_tolerance_px` ``(scale, lens_period_px) -> camera px``

References
----------
OpenCV 5.1 ``objdetect/aruco`` (``CharucoBoard``, ``CharucoDetector``,
``Board.matchImagePoints``); calibration-notes.md §6; D. C. Brown (1966) and OpenCV's
``calib3d`` camera model for the distortion.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import optimize, stats

from calibration.distortion import RadialDistortion, half_diagonal
from lfd.errors import CalibrationError

__all__ = ["BoardSpec", "PanelLocation", "corner_tolerance_px", "locate_panel", "render_markers"]

#: The ArUco dictionary of the boards lfd draws (250 markers: boards up to 500 squares).
DEFAULT_DICTIONARY = "DICT_5X5_250"

#: Fewest corners for a homography worth having, and the share of the board they must span.
MIN_CORNERS = 12
MIN_SPAN = 0.5

#: Significance (F-test on the corners) a lens distortion needs to be modelled when the
#: plain homography fits within its limits.
DISTORTION_P = 1e-3

#: Least change (lens periods, panel px) a significant distortion must make to the
#: corners' positions to be modelled: the registration's own floor (``_Registration``).
DISTORTION_EFFECT = 0.1

#: Largest modelled distortion accepted: ``|κ₁ + κ₂|`` over the half-diagonal (the
#: frame's corner moves by that share of the half-diagonal). Measured (sweep benchmark,
#: ``--principal-px 20 15``): with the principal point 2.5 % of the width off the frame's
#: centre, which equation (2) ignores, the solve stayed within the targets to 0.4 and
#: left them at 0.5.
MAX_DISTORTION_SHIFT = 0.4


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
        ``(3, 3)``: panel pixel coordinates to ideal (undistorted) camera pixel
        coordinates; the photo's pixel is then :attr:`distortion`'s (if any). Map points
        with :meth:`panel_to_camera`, which applies both.
    corners_found, corners_expected
        Chessboard corners detected and on the board.
    reprojection_rms
        RMS distance between detected corners and the chosen model's prediction, camera px.
    scale
        Camera pixels per panel pixel at the panel's centre (``√|det J|``).
    distortion
        The camera lens's radial distortion when modelled, else None (plain homography).
    distortion_reason
        Why the distortion was or was not modelled, one line ("" when not examined).
    """

    homography: NDArray[np.float64]
    corners_found: int
    corners_expected: int
    reprojection_rms: float
    scale: float
    distortion: RadialDistortion | None = None
    distortion_reason: str = ""

    def panel_to_camera(self, points: ArrayLike) -> NDArray[np.float64]:
        """Where panel points appear in the photo: the homography, then the distortion.

        Parameters
        ----------
        points
            ``(..., 2)`` panel pixel coordinates (pixel centres at integers).

        Returns
        -------
        NDArray[np.float64]
            ``(..., 2)`` camera pixel coordinates.
        """
        p = np.asarray(points, dtype=np.float64)
        flat = np.ascontiguousarray(p.reshape(-1, 2))
        if flat.shape[0] == 0:
            return flat.reshape(p.shape)
        mapped = cv2.perspectiveTransform(flat[None], self.homography)[0]
        if self.distortion is not None:
            mapped = self.distortion.distort(mapped)
        return mapped.reshape(p.shape)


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
    """Find the board in a photo: the panel → camera homography, and any lens distortion.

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

    Returns
    -------
    PanelLocation
        With :attr:`~PanelLocation.distortion` set when the corners demand a radial
        lens distortion (module docstring) and the reason either way.

    Raises
    ------
    CalibrationError
        No board found, too few corners or too little of the board seen ("markers
        missing"), corners that fit neither one homography nor one with radial
        distortion ("do not fit one plane"), or a distortion beyond
        :data:`MAX_DISTORTION_SHIFT` ("camera lens distortion too strong").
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
    plain = PanelLocation(
        homography / homography[2, 2], found, expected, rms, _local_scale(homography, centre)
    )
    corners = _Corners(
        object_points, image_points, (image.shape[1], image.shape[0]), (width, height),
        tolerance, homography,
    )  # fmt: skip

    def within(fit: _Fit | None) -> bool:
        return fit is not None and fit.inliers.sum() >= MIN_CORNERS and fit.rms <= limit

    plain_fits = keep.sum() >= MIN_CORNERS and rms <= limit
    k1 = corners.fit(1)
    if plain_fits:
        # The plain homography fits: model the lens only when the corners demand it.
        if not within(k1):
            return _with_reason(plain, "plain homography; no lens distortion fits the corners")
        assert k1 is not None
        straight = corners.fit(0, k1.fitted)  # the plain homography on the same corners
        demand = _demanded(corners, straight, k1, period, plain.scale)
        if demand is not None:
            return _with_reason(plain, f"plain homography (rms {rms:.2f} px); {demand}")
        reason = (
            f"homography + radial distortion k1: rms {rms:.2f} → {k1.rms:.2f} px, "
            f"{_significance(corners, straight, k1, period, plain.scale)}"
        )
    elif within(k1):
        assert k1 is not None
        reason = (
            f"homography + radial distortion k1: the plain homography leaves {rms:.2f} px "
            f"over {keep.sum()} corners (limit {limit:.2f}), this {k1.rms:.2f} px over "
            f"{k1.inliers.sum()}"
        )
    else:
        # κ₁ alone is not enough: κ₂ too, within the limits or it fails.
        k2 = corners.fit(2)
        if not within(k2):
            best = min((f for f in (k1, k2) if f is not None), key=lambda f: f.rms, default=None)
            tried = (
                f"; with a radial lens distortion (k1 {best.k1:.3f}, k2 {best.k2:.3f}) rms "
                f"{best.rms:.2f} px over {best.inliers.sum()} corners"
                if best is not None
                else ""
            )
            raise CalibrationError(
                f"markers in {name} do not fit one plane (rms {rms:.2f} px over {keep.sum()} "
                f"corners; limit {limit:.2f} px, corners within {tolerance:.2f} px){tried}",
                hint="the panel must be flat and still; check for motion blur, and for a "
                "camera lens distortion that radial k1, k2 about the photo's centre do not "
                "describe (undistort the photos with the camera's calibration, or use a "
                "longer focal length)",
            )
        assert k2 is not None
        return _distorted(
            k2, found, expected, centre, name,
            f"homography + radial distortion k1, k2: the plain homography leaves {rms:.2f} "
            f"px over {keep.sum()} corners (limit {limit:.2f}), k1 alone "
            f"{'does not fit' if k1 is None else f'{k1.rms:.2f} px'}, k1 and k2 "
            f"{k2.rms:.2f} px over {k2.inliers.sum()}",
        )  # fmt: skip
    # κ₁ is modelled; κ₂ as well only when the corners demand it over κ₁.
    k2 = corners.fit(2)
    if within(k2):
        assert k2 is not None
        simpler = corners.fit(1, k2.fitted)
        if simpler is not None and _demanded(corners, simpler, k2, period, plain.scale) is None:
            why = _significance(corners, simpler, k2, period, plain.scale)
            return _distorted(k2, found, expected, centre, name, f"{reason}; k2 as well: {why}")
    return _distorted(k1, found, expected, centre, name, reason)


@dataclass(frozen=True)
class _Fit:
    """Homography + radial distortion fitted to corners (:meth:`_Corners.fit`).

    ``terms`` = 0 (plain homography), 1 (``κ₁``) or 2 (``κ₁, κ₂``); ``inliers`` the corners
    within the tolerance of the result and ``rms`` over them (camera px); ``fitted`` the
    corners the last least-squares step used and ``ssr`` over them (px²).
    """

    terms: int
    homography: NDArray[np.float64]
    distortion: RadialDistortion
    inliers: NDArray[np.bool_]
    fitted: NDArray[np.bool_]
    rms: float
    ssr: float

    @property
    def k1(self) -> float:
        return self.distortion.k1

    @property
    def k2(self) -> float:
        return self.distortion.k2

    def predict(self, panel_points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Camera points, ``(n, 2)``, of panel points ``(n, 2)``."""
        ideal = cv2.perspectiveTransform(panel_points[None], self.homography)[0]
        return self.distortion.distort(ideal)


@dataclass(frozen=True)
class _Corners:
    """The detected corners and what fits them (homography, optionally radial distortion).

    In normalised coordinates, panel ``p̃ = (p − p_c)/s`` (``p_c`` the panel's centre,
    ``s`` half its larger side) and camera ``ũ = (u − c)/R`` (``c`` the frame's centre,
    ``R`` its half-diagonal), the model is ``ũ = q·(1 + κ₁|q|² + κ₂|q|⁴)`` with
    ``q = G(p̃)`` a homography, ``G₃₃ = 1`` (8 parameters; Hartley's normalisation keeps
    the problem well conditioned): :mod:`calibration.distortion` equation (2).
    """

    object_points: NDArray[np.float64]
    image_points: NDArray[np.float64]
    frame: tuple[int, int]
    panel: tuple[int, int]
    tolerance: float
    start: NDArray[np.float64]

    def fit(self, terms: int, mask: NDArray[np.bool_] | None = None) -> _Fit | None:
        """Fit ``terms`` radial coefficients (0–2) and a homography (None if it fails).

        Without ``mask``: robust first (soft-L1 at the tolerance) over every corner, then
        least squares (Levenberg–Marquardt) over the corners within the tolerance, twice.
        With ``mask``: least squares over those corners only (to compare models on the
        same corners). Residuals are camera px.
        """
        width, height = self.frame
        radius = half_diagonal(width, height)
        c = np.array([(width - 1) / 2, (height - 1) / 2])
        pc = np.array([(self.panel[0] - 1) / 2, (self.panel[1] - 1) / 2])
        ps = max(self.panel) / 2
        to_panel = np.array([[1 / ps, 0, -pc[0] / ps], [0, 1 / ps, -pc[1] / ps], [0, 0, 1]])
        to_camera = np.array(
            [[1 / radius, 0, -c[0] / radius], [0, 1 / radius, -c[1] / radius], [0, 0, 1]]
        )
        g0 = to_camera @ self.start @ np.linalg.inv(to_panel)
        if abs(g0[2, 2]) < 1e-12:  # pragma: no cover - the panel's centre at infinity
            return None
        g0 = g0 / g0[2, 2]
        pn = (self.object_points - pc) / ps
        un = (self.image_points - c) / radius

        def model(theta: NDArray[np.float64], points: NDArray[np.float64]) -> NDArray[np.float64]:
            g = np.append(theta[:8], 1.0).reshape(3, 3)
            z = points @ g[2, :2] + g[2, 2]
            q = (points @ g[:2, :2].T + g[:2, 2]) / z[:, None]
            if terms == 0:
                return q
            rho2 = np.sum(q * q, axis=1, keepdims=True)
            k2 = theta[9] if terms == 2 else 0.0
            return q * (1.0 + rho2 * (theta[8] + k2 * rho2))

        def residual(theta: NDArray[np.float64], use: NDArray[np.bool_]) -> NDArray[np.float64]:
            return ((model(theta, pn[use]) - un[use]) * radius).ravel()

        def errors(theta: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.linalg.norm(model(theta, pn) - un, axis=1) * radius

        theta = np.concatenate([g0.ravel()[:8], np.zeros(terms)])
        least = max(MIN_CORNERS // 2, 6)
        try:
            if mask is not None:
                fitted = mask
                if fitted.sum() < least:
                    return None
                theta = optimize.least_squares(residual, theta, args=(fitted,), method="lm").x
            else:
                everything = np.ones(len(pn), dtype=bool)
                theta = optimize.least_squares(
                    residual, theta, args=(everything,), loss="soft_l1", f_scale=self.tolerance
                ).x
                for _ in range(2):
                    fitted = errors(theta) <= self.tolerance
                    if fitted.sum() < least:
                        return None
                    theta = optimize.least_squares(residual, theta, args=(fitted,), method="lm").x
        except (ValueError, np.linalg.LinAlgError):  # pragma: no cover - degenerate corners
            return None
        if not np.all(np.isfinite(theta)):  # pragma: no cover
            return None
        error = errors(theta)
        g = np.append(theta[:8], 1.0).reshape(3, 3)
        homography = np.linalg.inv(to_camera) @ g @ to_panel
        k1 = float(theta[8]) if terms >= 1 else 0.0
        k2 = float(theta[9]) if terms == 2 else 0.0
        inliers = error <= self.tolerance if mask is None else fitted
        return _Fit(
            terms,
            homography / homography[2, 2],
            RadialDistortion(k1, k2, (float(c[0]), float(c[1])), radius),
            inliers,
            fitted,
            float(np.sqrt(np.mean(error[inliers] ** 2))) if inliers.any() else math.inf,
            float(np.sum(error[fitted] ** 2)),
        )


def _test(
    corners: _Corners, simpler: _Fit, richer: _Fit, period: float, scale: float
) -> tuple[float, float]:
    """F-test p-value of ``richer`` over ``simpler`` (fitted to the same corners) and its effect.

    ``2n`` residuals; the effect is the largest difference between the two models'
    predictions of those corners, in lens periods (``period`` panel px, ``scale`` camera
    px per panel px).
    """
    obj = corners.object_points[richer.fitted]
    dof = max(2 * len(obj) - 8 - richer.terms, 1)
    extra = richer.terms - simpler.terms
    f_value = max((simpler.ssr - richer.ssr) / extra / max(richer.ssr / dof, 1e-12), 0.0)
    p_value = float(stats.f.sf(f_value, extra, dof))
    shift = float(np.linalg.norm(richer.predict(obj) - simpler.predict(obj), axis=1).max())
    return p_value, shift / scale / period


def _demanded(
    corners: _Corners, simpler: _Fit | None, richer: _Fit, period: float, scale: float
) -> str | None:
    """None when the corners demand ``richer`` over ``simpler``, else why not (one line)."""
    term = "k1" if richer.terms == 1 else "k2"
    if simpler is None:  # pragma: no cover - the same corners fitted the richer model
        return f"the simpler model does not fit the corners {term} fits"
    p_value, effect = _test(corners, simpler, richer, period, scale)
    value = richer.k1 if richer.terms == 1 else richer.k2
    if p_value >= DISTORTION_P:
        return f"a lens distortion {term} {value:.4f} is not significant (F-test p = {p_value:.2f})"
    if effect <= DISTORTION_EFFECT:
        return (
            f"a lens distortion {term} {value:.4f} (p = {p_value:.1e}) moves the corners by "
            f"only {effect:.3f} lens periods, under {DISTORTION_EFFECT}"
        )
    return None


def _significance(
    corners: _Corners, simpler: _Fit | None, richer: _Fit, period: float, scale: float
) -> str:
    """ "F-test p = …, moving the corners by up to … lens periods" (the reason's end)."""
    if simpler is None:  # pragma: no cover
        return "the simpler model does not fit"
    p_value, effect = _test(corners, simpler, richer, period, scale)
    return f"F-test p = {p_value:.1e}, moving the corners by up to {effect:.2f} lens periods"


def _with_reason(location: PanelLocation, reason: str) -> PanelLocation:
    return dataclasses.replace(location, distortion=None, distortion_reason=reason)


def _distorted(
    fit: _Fit,
    found: int,
    expected: int,
    centre: NDArray[np.float64],
    name: str,
    reason: str,
) -> PanelLocation:
    """The location with a modelled distortion, refused beyond :data:`MAX_DISTORTION_SHIFT`."""
    if abs(fit.k1 + fit.k2) > MAX_DISTORTION_SHIFT or abs(fit.k1) > 2 * MAX_DISTORTION_SHIFT:
        raise CalibrationError(
            f"camera lens distortion too strong in {name}: radial k1 {fit.k1:.3f}, k2 "
            f"{fit.k2:.3f} over the frame's half-diagonal move its corner by "
            f"{100 * (fit.k1 + fit.k2):+.0f}% (modelled up to ±{100 * MAX_DISTORTION_SHIFT:.0f}%)",
            hint="use a camera lens with less distortion (a longer focal length, not the "
            "ultra-wide), or undistort the photos with the camera's calibration first",
        )
    location = PanelLocation(fit.homography, found, expected, fit.rms, 1.0, fit.distortion, reason)
    return dataclasses.replace(location, scale=_local_scale(location.panel_to_camera, centre))


def _local_scale(to_camera: Any, point: NDArray[np.float64]) -> float:
    """``√|det J|`` of a panel → camera map at a panel point: camera px per panel px.

    ``to_camera`` maps ``(n, 2)`` panel points to camera points, or is a ``(3, 3)``
    homography.
    """
    if isinstance(to_camera, np.ndarray):
        homography = to_camera

        def to_camera(p: NDArray[np.float64]) -> NDArray[np.float64]:
            return cv2.perspectiveTransform(p[None], homography)[0]

    steps = point[None, :] + np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    mapped = to_camera(steps)
    jacobian = np.column_stack([mapped[1] - mapped[0], mapped[2] - mapped[0]])
    return float(np.sqrt(abs(np.linalg.det(jacobian))))
