"""The ``none`` inpainting method: holes stay as rendered (black), to be seen.

Public API
----------
- :func:`inpaint` ``(request) -> NDArray``
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from conversion.inpaint import InpaintRequest

__all__ = ["inpaint"]


def inpaint(request: InpaintRequest) -> NDArray[np.uint8]:
    """Return the rendered views unchanged (``(N, H, W, 3)``, 0 at holes)."""
    return request.rendered.views.copy()
