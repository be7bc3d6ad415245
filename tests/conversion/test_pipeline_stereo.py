"""convert(..., other_eye=...): the pair's geometry, the right eye's pixels, refusals."""

from __future__ import annotations

import numpy as np
import pytest

from conversion.inputs import depth_from_array
from conversion.pipeline import convert
from conversion.stereo import OtherEye, stereo_depth
from conversion.stereo.pairs import StereoPair
from lfd.errors import InputError
from tests.conversion.stereo.test_stereo import synthetic_pair


def test_the_middle_view_is_the_true_view_halfway_between_the_eyes() -> None:
    """Given both eyes' true disparity, the quilt's middle view (0.5 baselines) is the real
    halfway view, framed like the source and moved by the rig's convergence shift."""
    import cv2

    left, right, truth, middle = synthetic_pair(middle=True)
    truth_right = np.full_like(truth, 8.0)
    truth_right[60:140, 80:160] = 20.0  # the square, where the right eye sees it
    depth = depth_from_array(truth, "disparity")
    results = [convert(left, depth=depth, views=5, other_eye=OtherEye(right, truth_right, fill),
                       fit="contain", inpaint="telea") for fill in (True, False)]  # fmt: skip
    rig = results[0].stereo
    assert rig is not None and rig.positions[2] == pytest.approx(0.5)
    assert np.all(np.diff(rig.positions) > 0) and rig.from_other_eye > 0.2
    framed = convert(middle, depth=np.ones(truth.shape), views=1, fit="contain").picture
    size = (framed.shape[1], framed.shape[0])
    shift = 0.5 * rig.focal_disparity
    reference = cv2.warpAffine(framed, np.float32([[1, 0, shift], [0, 1, 0]]), size,
                               flags=cv2.INTER_LINEAR)  # fmt: skip
    inner = np.s_[100:-100, int(np.ceil(abs(shift))) + 8 : -8]  # inside the padding
    errors = [np.abs(r.views[2].astype(int) - reference.astype(int)).mean(axis=2)[inner]
              for r in results]  # fmt: skip
    assert errors[0].mean() < 3.0  # the true view, up to resampling (measured 0.6)
    # Where the left eye alone had to invent pixels (1290 here), the right eye's real ones
    # are right: measured 4.6 against 21.9 levels of mean error.
    invented = results[1].holes[2][inner]
    assert invented.sum() > 500
    assert errors[0][invented].mean() < 0.5 * errors[1][invented].mean()


def test_filling_from_the_right_eye_leaves_fewer_invented_pixels() -> None:
    left, right, _ = synthetic_pair()
    found = stereo_depth(StereoPair(left, right, "synthetic"))
    both = convert(left, depth=found.depth, views=5, other_eye=found.other_eye)
    alone = convert(left, depth=found.depth, views=5,
                    other_eye=OtherEye(found.other_eye.image, found.other_eye.disparity, False))  # fmt: skip
    assert both.stereo is not None and both.stereo.from_other_eye > 0.2
    # holes = what was inpainted: only what neither eye saw, with the right eye's fill.
    assert both.holes.sum() < 0.8 * alone.holes.sum()
    assert np.array_equal(both.stereo.positions, alone.stereo.positions)  # type: ignore[union-attr]
    assert any("from the right eye's pixels" in note for note in both.warnings)


def test_other_eye_refusals_and_the_flat_pair() -> None:
    left, right, truth = synthetic_pair()
    depth = depth_from_array(truth, "disparity")
    with pytest.raises(InputError, match="same-size right eye"):
        convert(left, depth=depth, views=3, other_eye=OtherEye(right[:, :100], truth[:, :100]))
    with pytest.raises(InputError, match="disparity"):
        convert(left, depth=depth_from_array(truth, "inverse"), views=3,
                other_eye=OtherEye(right, truth))  # fmt: skip
    flat = depth_from_array(np.full_like(truth, 8.0), "disparity")
    result = convert(left, depth=flat, views=3, other_eye=OtherEye(right, np.full_like(truth, 8.0)))
    assert result.stereo is None
    assert any("views from the left eye alone" in note for note in result.warnings)
