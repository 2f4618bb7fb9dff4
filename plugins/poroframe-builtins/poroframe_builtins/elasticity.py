"""Entry point ``elasticity``: registers the solid's built-in stress law
(:mod:`poroframe_builtins.laws.linear_elastic`)."""

from __future__ import annotations

from poroframe.core import hookimpl

from poroframe_builtins.laws.linear_elastic import LAW, POISSON, YOUNG, lame  # noqa: F401 (public names)
from poroframe_builtins.laws.linear_elastic import build as linear_elastic  # noqa: F401


@hookimpl
def poroframe_register_laws(register):
    register(LAW)
