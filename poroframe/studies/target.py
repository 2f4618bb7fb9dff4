"""The calibration target contract: a kind a plugin registers, and the curve it builds."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from poroframe.core.parameter import Parameter
from poroframe.errors import ScenarioError

MIN_SAMPLES = 10                    # a window with fewer samples of the target is refused


@dataclass(frozen=True)
class Target:
    """What a calibration fits: a median curve with its quartile band, and named levels.

    Attributes:
        label: which data (``all``, ``subject 008``).
        recordings: how many measured curves the median is of.
        t: times of the window [s, the model's time less its stabilisation].
        median, q25, q75: the target curve and its interquartile band at ``t`` [probe unit].
        levels: named scalar levels of the data (reported, compared by the kind's metrics).
        what: the target in words, for the fitted scenario's description.
        axis: the y-axis label of ``fit.png``.
    """

    label: str
    recordings: int
    t: np.ndarray
    median: np.ndarray
    q25: np.ndarray
    q75: np.ndarray
    levels: dict
    what: str = ""
    axis: str = ""


@dataclass(frozen=True)
class TargetKind:
    """A kind of calibration target, selected by ``[target] kind = NAME``.

    Attributes:
        name: the kind's name.
        description: one line for the reference.
        parameters: its scalar keys (of ``[target]``, or of ``[calibration]`` in older files).
        extra: its other keys (lists), checked by ``prepare``.
        probe: the simulated probe compared with the target unless the file names another.
        prepare: ``(values, folder, source, where) -> settings``: check the validated keys before
            anything runs (``folder``: the calibration file's, for relative paths; errors name
            ``where.KEY``) and return what ``build`` needs.
        build: ``(settings, start, end, source) -> Target`` over the window [start, end] s
            (use :func:`window`).
        metrics: ``(t, y, target) -> dict``: the kind's own fit metrics of a simulated curve
            (time [s], probe values) besides the RMSE and the time inside the band.
    """

    name: str
    description: str
    parameters: tuple[Parameter, ...]
    extra: tuple[str, ...]
    probe: str
    prepare: Callable[[Mapping[str, Any], Path, str, str], Mapping[str, Any]]
    build: Callable[[Mapping[str, Any], float, float, str], Target]
    metrics: Callable[[np.ndarray, np.ndarray, Target], dict]

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters) + self.extra


def window(t: np.ndarray, start: float, end: float, source: str) -> np.ndarray:
    """The times of grid ``t`` inside [start, min(end, t[-1])]; refused with fewer than
    :data:`MIN_SAMPLES` of them."""
    end = min(end, t[-1])
    t = t[(t >= start) & (t <= end)]
    if len(t) < MIN_SAMPLES:
        raise ScenarioError(source, "calibration.start", f"the window [{start:g}, {end:g}] s "
                            f"holds fewer than {MIN_SAMPLES} samples of the recordings")
    return t
