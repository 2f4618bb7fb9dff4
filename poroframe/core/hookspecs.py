"""The hooks a poroframe plugin (any object in the ``poroframe`` entry-point group) may implement, each given a ``register`` callable to call once per thing it provides."""

from __future__ import annotations

from typing import Callable

import pluggy

PROJECT = "poroframe"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)
# Registering two things of the same kind and name is an error that names both plugins
# (poroframe.core.plugin.collect); hooks return nothing. The built-in phases in
# plugins/poroframe-builtins are found through the entry points like any other plugin.


@hookspec
def poroframe_register_phases(register: Callable) -> None:
    """Register phase types.

    Call ``register(phase_type)`` with a :class:`poroframe.core.phase.PhaseType` for each phase
    (solid, interstitial fluid, ...) this plugin provides. A scenario selects a phase by the
    type's ``name`` as a table ``[phases.NAME]``.
    """


@hookspec
def poroframe_register_laws(register: Callable) -> None:
    """Register laws (swappable constitutive choices) a phase can be configured with.

    Call ``register(law)`` with a :class:`poroframe.core.Law`. A phase declares law slots
    (:class:`poroframe.core.LawSlot`, e.g. the solid's ``stress_law`` of kind ``solid.stress``),
    each with a contract (a :class:`typing.Protocol`) that what the law's ``build`` returns must
    satisfy; the scenario picks a law of that kind by name, and the law's own parameters join
    the phase's table (a name already used there is an error).
    """


@hookspec
def poroframe_register_geometries(register: Callable) -> None:
    """Register geometry kinds (mesh generators and readers).

    Call ``register(geometry_type)`` with a :class:`poroframe.core.geometry.GeometryType`; a
    scenario selects it with ``[geometry] kind = NAME``.
    """


@hookspec
def poroframe_register_targets(register: Callable) -> None:
    """Register calibration target kinds.

    Call ``register(kind)`` with a :class:`poroframe.studies.target.TargetKind`: its ``name``,
    the keys of its ``[target]`` table (``parameters``, ``extra``), the probe it compares by
    default, ``prepare`` (check those keys before anything runs), ``build`` (the target curve,
    its band and levels over a window) and ``metrics`` (its own fit metrics of a simulated
    curve). A calibration file selects a kind with ``[target] kind = NAME``; without one, the
    only kind installed.
    """


@hookspec
def poroframe_register_commands(register: Callable) -> None:
    """Register ``poroframe`` sub-commands.

    Call ``register(command)`` with a :class:`poroframe.cli.Command`: its ``name``, a one-line
    ``help``, ``add_arguments(parser)`` (an :class:`argparse.ArgumentParser` of its own) and
    ``run(args) -> exit status``. A name already used by a core command or another plugin is
    an error naming both.
    """
