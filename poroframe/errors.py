"""Errors poroframe reports to its users, each with the exit status it maps to."""

from __future__ import annotations


class PoroframeError(Exception):
    """Base class. ``exit_code`` is what ``poroframe`` exits with."""

    exit_code = 1


class ScenarioError(PoroframeError):
    """Bad input: a scenario file, a ``--set`` override or a plugin combination. Exit 2.

    Args:
        source: the file (or ``--set``) the bad value came from.
        where: the TOML table and key, dotted (``phases.solid.nu``); empty for the whole file.
        message: what is wrong and what is allowed.
    """

    exit_code = 2

    def __init__(self, source: str, where: str, message: str):
        self.source, self.where, self.message = source, where, message
        location = f"{source}: [{where}]" if where else f"{source}"
        super().__init__(f"{location}: {message}")

    def __reduce__(self):   # picklable: broadcast from rank 0 to the others
        return type(self), (self.source, self.where, self.message)


class PluginError(PoroframeError):
    """Plugins that cannot work together (missing, duplicated or circular state quantities; a law that breaks its contract). Exit 2."""

    exit_code = 2


class SolveError(PoroframeError):
    """A run that cannot continue: says what failed and where (step, time, field). Exit 1.

    ``retry``: whether a shorter time step may cure it (False: the time loop stops at once).
    """

    exit_code = 1

    def __init__(self, message: str, retry: bool = True):
        self.retry = retry
        super().__init__(message)

    def __reduce__(self):
        return type(self), (str(self), self.retry)


class RunStopped(PoroframeError):
    """A run stopped by SIGTERM/SIGUSR1 at the end of a step (resumable). Exit 3."""

    exit_code = 3
