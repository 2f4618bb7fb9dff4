"""Plugin discovery (poroframe.core.plugin): entry points, per-run managers, duplicate names (of commands too)."""

import pytest

from poroframe.errors import PluginError
from poroframe.core.hookspecs import hookimpl
from poroframe.core.phase import ConstitutiveLaw
from poroframe.core.plugin import load_registry, make_plugin_manager


def test_builtins_come_through_entry_points():
    registry = load_registry()
    assert {"solid", "interstitial_fluid"} <= set(registry.phases)
    assert ("solid.stress", "linear_elastic") in registry.laws
    assert {"column", "file"} <= set(registry.geometries)
    assert registry.provider[("phase", "solid")] == "solid"
    assert dict(registry.plugins)["solid"].startswith("poroframe-builtins")
    assert registry.provider[("target", "ldf")] == "ldf" and "experiment" in registry.commands   # poroframe-ldf


def test_each_run_gets_its_own_manager():
    assert make_plugin_manager() is not make_plugin_manager()


class Clash:
    @hookimpl
    def poroframe_register_laws(self, register):
        register(ConstitutiveLaw("solid.stress", "linear_elastic", "a clash", (), lambda p: None))


class CommandClash:
    @hookimpl
    def poroframe_register_commands(self, register):
        from poroframe.cli import Command

        register(Command("run", "a clash", lambda parser: None, lambda args: 0))


def test_a_name_registered_twice_names_both_plugins():
    with pytest.raises(PluginError, match="law 'solid.stress.linear_elastic' is registered twice: by plugin '.*' and by plugin '.*'"):
        load_registry([Clash()])
    from poroframe.cli import commands          # a plugin's command may not take a core command's name

    with pytest.raises(PluginError, match="command 'run' is registered twice: by poroframe .* and by plugin '.*'"):
        commands(load_registry([CommandClash()]))


class Misspelt:
    @hookimpl
    def poroframe_register_phase(self, register):  # missing 's': matches no hook
        pass


def test_an_implementation_that_matches_no_hook_is_an_error():
    from pluggy import PluginValidationError

    with pytest.raises(PluginValidationError):
        make_plugin_manager([Misspelt()])


def test_every_hook_is_documented():
    from poroframe.core import hookspecs

    for name in dir(hookspecs):
        if name.startswith("poroframe_"):
            doc = getattr(hookspecs, name).__doc__
            assert doc and "register(" in doc, name
