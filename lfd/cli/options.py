"""Option types shared by the commands: numbers with a finite, documented range.

``click.FloatRange`` lets NaN through (every comparison with NaN is false) and, without a
maximum, infinity too: ``--timeout inf`` on a stalled panel or ``--seconds nan`` would
never end. :class:`FiniteFloat` refuses both before the range check, and every numeric
option names its bounds (listed in ``docs/hardening.md``).
"""

from __future__ import annotations

import math
from typing import Any

import click

__all__ = ["DEPTH_KIND_NAMES", "INPAINT_NAMES", "MAX_SECONDS", "MAX_TIMEOUT_S", "FiniteFloat"]

# Spelled out so `--help` imports no numpy or conversion module; the convert and views CLI
# tests check them against conversion.inputs.DEPTH_KINDS and
# conversion.inpaint.INPAINT_METHODS.
DEPTH_KIND_NAMES: tuple[str, ...] = ("inverse", "metric", "disparity")
INPAINT_NAMES: tuple[str, ...] = (
    "none",
    "telea",
    "ns",
    "layered",
    "diffusion",
    "exemplar",
    "continuation",
)

#: Longest ``--seconds`` a command runs for (a bit over 11 days); no option means "until stopped".
MAX_SECONDS = 1e6
#: Longest wait for one reply from a panel, seconds.
MAX_TIMEOUT_S = 600.0


class FiniteFloat(click.FloatRange):
    """A float option that must be finite (no ``nan``, ``inf``) and within a range.

    Parameters are those of :class:`click.FloatRange` (``min``, ``max``, ``min_open``,
    ``max_open``); ``clamp`` is not offered: an out-of-range value is an error.
    """

    name = "finite float"

    def __init__(
        self,
        min: float | None = None,
        max: float | None = None,
        *,
        min_open: bool = False,
        max_open: bool = False,
    ) -> None:
        super().__init__(min=min, max=max, min_open=min_open, max_open=max_open)

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Any:
        number = click.FLOAT.convert(value, param, ctx)
        if not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return super().convert(number, param, ctx)
