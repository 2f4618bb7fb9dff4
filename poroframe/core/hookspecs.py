"""The hooks a poroframe plugin may implement.

A plugin is any module or object exposed in the ``poroframe`` entry-point group (the built-in
phases in ``plugins/poroframe-builtins`` are found the same way). Each hook receives a
``register`` callable and calls it once per thing it provides; registering two things of the
same kind and name is an error that names both plugins. Hooks return nothing.
"""

from __future__ import annotations

from typing import Callable

import pluggy

PROJECT = "poroframe"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


@hookspec
def poroframe_register_phases(register: Callable) -> None:
    """Register phase types.

    Call ``register(phase_type)`` with a :class:`poroframe.core.phase.PhaseType` for each phase
    (solid, interstitial fluid, ...) this plugin provides. A scenario selects a phase by the
    type's ``name`` as a table ``[phases.NAME]``.
    """


@hookspec
def poroframe_register_laws(register: Callable) -> None:
    """Register constitutive laws a phase can be configured with.

    Call ``register(law)`` with a :class:`poroframe.core.phase.ConstitutiveLaw`. A phase declares
    slots (e.g. the solid's ``stress_law`` of kind ``solid.stress``); the scenario picks a law
    of that kind by name, and the law's own parameters join the phase's table.
    """


@hookspec
def poroframe_register_geometries(register: Callable) -> None:
    """Register geometry kinds (mesh generators and readers).

    Call ``register(geometry_type)`` with a :class:`poroframe.core.geometry.GeometryType`; a
    scenario selects it with ``[geometry] kind = NAME``.
    """
