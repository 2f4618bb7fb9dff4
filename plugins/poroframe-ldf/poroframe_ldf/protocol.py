"""The 4-cycle indentation protocol of the LDF study: its windows, and the ischaemia and hyperaemia levels of a cycle."""

from __future__ import annotations

import numpy as np

BASAL = (-60.0, -0.5)                                                         # s, before the first load
HOLDS = ((22.0, 80.0), (187.0, 249.0), (389.0, 452.0), (590.0, 664.0))       # s, load plateaus
RELEASES = ((80.0, 167.0), (249.0, 350.0), (452.0, 557.0), (664.0, 780.0))   # s, unload → next load
LOADS = {"15 kPa": (0, 1), "31 kPa": (2, 3)}                                 # load -> its cycles
CYCLES = range(4)


def window(time, values, span):
    """The ``values`` at the ``time`` [s] inside ``span`` = (start, end)."""
    mask = (time >= span[0]) & (time <= span[1])
    return values[mask]


def ischaemia(time, values, cycle: int) -> float:
    """The ischaemia level of a cycle: the median of the signal over its hold plateau."""
    return float(np.median(window(time, values, HOLDS[cycle])))


def hyperaemia(time, values, cycle: int) -> float:
    """The hyperaemia peak of a cycle: the maximum from the start of unloading to the next load."""
    return float(np.max(window(time, values, RELEASES[cycle])))


def uncovered(time) -> list[tuple[float, float]]:
    """The protocol's windows (basal, holds, releases) [s] in which ``time`` has no sample."""
    return [span for span in (BASAL, *HOLDS, *RELEASES) if not ((time >= span[0]) & (time <= span[1])).any()]


LEVELS = {"ischaemia": ischaemia, "hyperaemia": hyperaemia}     # condition -> level of a cycle


def in_window(condition: str, cycle: int, start: float, end: float) -> bool:
    """Whether a cycle's level can be read from a signal over [start, end] s (a hyperaemia peak
    comes within 60 s of unloading)."""
    if condition == "ischaemia":
        return HOLDS[cycle][0] >= start and HOLDS[cycle][1] <= end
    return RELEASES[cycle][0] >= start and RELEASES[cycle][0] + 60.0 <= end
