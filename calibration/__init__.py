"""Calibration at the panel: measure a lenticular panel's lens with a camera.

One module per step (imports are explicit; nothing heavy loads on ``import calibration``):

- :mod:`calibration.phase`: per-subpixel lens phase ``z`` and the lens as a plane
  (:class:`~calibration.phase.LensPlane`), to and from the profile's pitch/slope/center.
- :mod:`calibration.viewpoint`: the phase a viewer sees (0.5 at the nominal position).
- :mod:`calibration.transfer`: tone curves (sRGB, gamma, linear).
- :mod:`calibration.camera`: :class:`~calibration.camera.CameraConfig`,
  :class:`~calibration.camera.PanelOptics` (JSON/``KEY=VALUE`` loadable), the homography.
- :mod:`calibration.simulate`: the physical simulator (lens, crosstalk, camera, noise).
- :mod:`calibration.patterns`: moiré fringe sets, flat fields, markers, ``manifest.json``.
- :mod:`calibration.markers`: ChArUco board; locate the panel in a photo.
- :mod:`calibration.moire`: phase-shift demodulation, fringe frequency and plane fits.
- :mod:`calibration.solve`: pitch, slope and center with uncertainty, model selection.
- :mod:`calibration.result`: :class:`~calibration.result.CalibrationResult`.
- :mod:`calibration.tone_patterns`: grey/channel ramps and exposure brackets for tone.
- :mod:`calibration.camera_response`: the camera's curve, known or recovered from
  brackets (``cv2.createCalibrateDebevec``).
- :mod:`calibration.tone`: each channel's tone response (gamma, or a LUT when residuals
  demand it), ``.cube`` output, CIEDE2000 verification.
- :mod:`calibration.live`: ``lfd calibrate --camera``: show patterns, capture (a real
  ``VideoCapture`` or the shipped simulated camera), solve coarse to fine, store.

The arrow points one way: ``calibration`` uses :mod:`conversion` and :mod:`lfd.profiles`,
never the reverse. Background: ``calibration-notes.md`` §2 (moiré), §2.4 (distance).
"""

from conversion._numba_cache import configure_numba_cache

# Before any kernel module imports numba: a read-only install needs a writable cache folder.
configure_numba_cache()
