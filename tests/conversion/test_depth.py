"""Depth backends (registry, given, heuristic) and the depth clean-up."""

from __future__ import annotations

import numpy as np
import pytest

import conversion.depth as depth_module
from conversion.depth import DEPTH_BACKENDS, best_backend, estimate_depth
from conversion.depth.cleanup import fill_unknown_depth, grow_foreground, resize_depth, smooth_depth
from conversion.inputs import depth_from_array
from lfd.errors import BackendUnavailableError, InputError


def _fill_reference(values: np.ndarray) -> np.ndarray:
    """Plain loops: each unknown takes the smaller of its nearest known row neighbours."""
    out = values.copy()
    for y in range(values.shape[0]):
        known = np.flatnonzero(np.isfinite(values[y]))
        for x in np.flatnonzero(~np.isfinite(values[y])):
            left = known[known < x]
            right = known[known > x]
            candidates = ([values[y, left[-1]]] if left.size else []) + (
                [values[y, right[0]]] if right.size else []
            )
            out[y, x] = min(candidates) if candidates else np.nan
    return out


@pytest.mark.parametrize("seed", range(5))
def test_unknown_depth_is_filled_from_the_background_side(seed: int) -> None:
    rng = np.random.default_rng(seed)
    values = rng.uniform(0, 10, (8, 30)).astype(np.float32)
    values[rng.random(values.shape) < 0.3] = np.nan
    values[2, 5:25] = np.nan
    np.testing.assert_array_equal(fill_unknown_depth(values), _fill_reference(values))


def test_unknown_rows_and_empty_maps() -> None:
    values = np.array([[1.0, 2.0], [np.nan, np.nan], [5.0, 0.5]], np.float32)
    np.testing.assert_array_equal(fill_unknown_depth(values), [[1, 2], [1, 0.5], [5, 0.5]])
    with pytest.raises(InputError, match="no known value"):
        fill_unknown_depth(np.full((3, 3), np.nan))


def test_median_keeps_steps_and_removes_speckle() -> None:
    values = np.zeros((9, 9), np.float32)
    values[:, 5:] = 4.0
    values[2, 2] = 9.0  # a speckle
    smoothed = smooth_depth(values, size=3)
    assert smoothed[2, 2] == 0.0
    np.testing.assert_array_equal(
        smoothed[:, [3, 4, 5, 6]], values[:, [3, 4, 5, 6]] * (values[:, [3, 4, 5, 6]] > 0)
    )


def test_shrinking_depth_keeps_thin_foreground() -> None:
    values = np.zeros((40, 40), np.float32)
    values[:, 17] = 5.0  # a one-pixel pole
    small = resize_depth(values, (10, 10))
    assert (small.max(axis=1) == 5.0).all()
    metric = np.full((40, 40), 3.0, np.float32)
    metric[:, 17] = 1.0  # near in metric depth is small
    assert (resize_depth(metric, (10, 10), nearer="smaller").min(axis=1) == 1.0).all()
    assert np.isnan(resize_depth(np.full((4, 4), np.nan), (2, 2))).all()


def test_mixed_edge_pixels_grow_into_the_foreground() -> None:
    image = np.zeros((1, 8, 3), np.uint8)
    image[0, 5:] = 200  # foreground colour
    image[0, 4] = 100  # a mixed pixel on the background side
    disparity = np.array([[0, 0, 0, 0, 0, 3, 3, 3]], np.float32)
    grown = grow_foreground(disparity, image, threshold=1.0)
    np.testing.assert_array_equal(grown, [[0, 0, 0, 0, 3, 3, 3, 3]])
    image[0, 4] = 0  # a clean edge: nothing grows
    np.testing.assert_array_equal(grow_foreground(disparity, image, threshold=1.0), disparity)


def test_registry_names_the_backends() -> None:
    names = ["given", "heuristic", "depth-anything-v2", "video-depth-anything-small"]
    assert list(DEPTH_BACKENDS) == names
    with pytest.raises(InputError, match=f"valid: auto, {', '.join(names)}"):
        estimate_depth(np.zeros((4, 4, 3), np.uint8), "midas")


def test_a_missing_model_backend_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(
        DEPTH_BACKENDS, "depth-anything-v2", ("conversion.depth._absent_for_test", "estimate")
    )
    with pytest.raises(BackendUnavailableError, match=r"depth-anything-v2.*lfd\[ml\]"):
        estimate_depth(np.zeros((4, 4, 3), np.uint8), "depth-anything-v2")
    assert best_backend() == "heuristic"
    assert not depth_module.backend_available("depth-anything-v2")


def test_heuristic_says_it_is_a_guess_and_puts_the_subject_in_front() -> None:
    image = np.full((60, 80, 3), (40, 120, 200), np.uint8)  # a blue background
    image[20:45, 30:50] = (230, 200, 40)  # a yellow subject in the centre
    result = estimate_depth(image, "heuristic")
    assert result.is_guess and result.kind == "inverse"
    assert "rough guess" in result.warnings[0]
    assert result.values[32, 40] > result.values[5, 5] + 0.3
    uniform = estimate_depth(np.full((60, 80, 3), 128, np.uint8), "heuristic").values
    assert uniform[55].mean() > uniform[5].mean()  # the ground comes closer at the bottom


def test_given_depth_is_resized_when_only_the_size_differs() -> None:
    image = np.zeros((20, 40, 3), np.uint8)
    result = estimate_depth(image, "given", depth=depth_from_array(np.ones((10, 20)), "inverse"))
    assert result.values.shape == (20, 40) and "resized" in result.warnings[0]
    with pytest.raises(InputError, match="aspect"):
        estimate_depth(image, "given", depth=depth_from_array(np.ones((20, 20)), "inverse"))
    with pytest.raises(InputError, match="needs a depth map"):
        estimate_depth(image, "given")
