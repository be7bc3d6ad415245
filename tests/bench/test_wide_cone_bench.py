"""The wide-cone benchmark's toed-in rig: the homography that scores it is exact."""

from __future__ import annotations

import cv2
import numpy as np

from bench.wide_cone_bench import converged_scenes, raycast_toed_in, toed_in_homography
from conversion.geometry import camera_rig
from conversion.metrics import psnr
from conversion.samples import raycast


def test_an_off_axis_view_mapped_by_the_rotation_is_the_toed_in_view() -> None:
    width, height = 96, 72
    scene = converged_scenes()["converged: still life"]
    cameras = camera_rig(5, 40.0, width, height)
    for camera in cameras:
        yaw = -camera.theta
        toed_in = raycast_toed_in(scene, camera.x, yaw, camera.fx, width, height)
        off_axis = raycast(scene, camera, width, height)[0]
        matrix = toed_in_homography(camera, yaw, width)
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        mapped = cv2.warpPerspective(off_axis, matrix, (width, height), flags=flags)
        inside = cv2.warpPerspective(np.ones((height, width), np.uint8), matrix,
                                     (width, height), flags=cv2.INTER_NEAREST | flags)  # fmt: skip
        inside = cv2.erode(inside, np.ones((3, 3), np.uint8)) > 0
        if camera.theta == 0:
            np.testing.assert_allclose(matrix, np.eye(3), atol=1e-12)
            np.testing.assert_array_equal(toed_in, off_axis)
            continue
        assert inside.mean() > 0.7
        # Mapped: equal up to the bilinear resampling; unmapped: a different picture.
        assert psnr(mapped, toed_in, mask=inside) > 22.0
        assert psnr(off_axis, toed_in, mask=inside) < psnr(mapped, toed_in, mask=inside) - 6.0
