"""Time curves for loads and boundary values: piecewise tables with linear, half-cosine or step
interpolation (a linear ramp, a half-cosine ramp and a constant are special cases)."""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

INTERPOLATIONS = ("linear", "half_cosine", "step")


@dataclass(frozen=True)
class Curve:
    """``value(t)`` through the points ``(times[i], values[i])``.

    Between two points the value follows ``interpolation``: ``linear``; ``half_cosine``
    (``a + (b - a)·½(1 - cos(π (t - t0)/(t1 - t0)))``, zero slope at both ends); or ``step``
    (held at the left value). Two points with the same time make a jump; at that instant the
    later value applies. Before the first point and after the last the value is held.
    Times in s; values in the unit of whatever the curve drives.
    """

    times: tuple[float, ...]
    values: tuple[float, ...]
    interpolation: str = "linear"

    def __call__(self, t: float) -> float:
        j = bisect.bisect_right(self.times, t) - 1
        if j < 0:
            return self.values[0]
        if j >= len(self.times) - 1:
            return self.values[-1]
        t0, t1 = self.times[j], self.times[j + 1]
        a, b = self.values[j], self.values[j + 1]
        s = (t - t0) / (t1 - t0)
        if self.interpolation == "linear":
            return a + (b - a) * s
        if self.interpolation == "half_cosine":
            return a + (b - a) * 0.5 * (1.0 - math.cos(math.pi * s))
        return a

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """The times at which the curve changes character (for step control)."""
        return tuple(sorted(set(self.times)))

    @property
    def onsets(self) -> tuple[float, ...]:
        """The times at which the curve leaves a constant stretch (held before its first point,
        or equal values at two successive points) to change: where a load starts to move."""
        out = []
        for i in range(len(self.times) - 1):
            held = i == 0 or self.values[i - 1] == self.values[i]
            if held and self.values[i + 1] != self.values[i] and self.times[i + 1] > self.times[i]:
                out.append(self.times[i])
        return tuple(out)

    @staticmethod
    def constant(value: float) -> "Curve":
        return Curve((0.0,), (float(value),))


@dataclass(frozen=True)
class Value:
    """A boundary or load value: ``offset + scale · curve(t)`` (a constant is a one-point curve).

    ``from_initial`` marks a value relative to the field's initial state (``"initial"`` in a
    scenario); the model then sets ``offset`` to that initial value.
    """

    curve: Curve
    scale: float = 1.0
    label: str = ""
    from_initial: bool = False
    offset: float = 0.0

    def __call__(self, t: float) -> float:
        return self.offset + self.scale * self.curve(t)
