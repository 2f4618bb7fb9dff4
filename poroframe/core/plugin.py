"""Finding plugins through the ``poroframe`` entry points and collecting what they register, with a plugin manager made per run (none at import)."""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Iterable, Mapping

import pluggy

from poroframe.core import hookspecs
from poroframe.errors import PluginError

ENTRY_POINT_GROUP = "poroframe"


def make_plugin_manager(extra_plugins: Iterable[Any] = (), entry_points: bool = True) -> pluggy.PluginManager:
    """A new plugin manager with the entry-point plugins (and ``extra_plugins``, for tests)."""
    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    if entry_points:
        pm.load_setuptools_entrypoints(ENTRY_POINT_GROUP)
    for plugin in extra_plugins:
        pm.register(plugin)
    pm.check_pending()
    return pm


@dataclass(frozen=True)
class Registry:
    """Everything the plugins registered, by name, with the plugin that provided each."""

    phases: Mapping[str, Any]
    laws: Mapping[tuple[str, str], Any]
    geometries: Mapping[str, Any]
    provider: Mapping[tuple[str, str], str]   # (what, name) -> plugin name
    plugins: tuple[tuple[str, str], ...]      # (plugin name, distribution version)
    targets: Mapping[str, Any] = MappingProxyType({})    # calibration target kinds
    commands: Mapping[str, Any] = MappingProxyType({})   # poroframe sub-commands

    def laws_of_kind(self, kind: str) -> dict[str, Any]:
        return {name: law for (k, name), law in self.laws.items() if k == kind}


def _plugin_versions(pm: pluggy.PluginManager) -> tuple[tuple[str, str], ...]:
    versions = {}
    for plugin, dist in pm.list_plugin_distinfo():
        versions[pm.get_name(plugin)] = f"{dist.project_name} {dist.version}"
    return tuple(sorted((name, versions.get(name, "(not from a distribution)"))
                        for name, _ in pm.list_name_plugin()))


def collect(pm: pluggy.PluginManager) -> Registry:
    """Call every registration hook; fail on a name registered twice, naming both plugins."""
    phases: dict[str, Any] = {}
    laws: dict[tuple[str, str], Any] = {}
    geometries: dict[str, Any] = {}
    targets: dict[str, Any] = {}
    commands: dict[str, Any] = {}
    provider: dict[tuple[str, str], str] = {}

    def registrar(what: str, store: dict, key_of, plugin_name: str):
        def register(item) -> None:
            key = key_of(item)
            label = ".".join(key) if isinstance(key, tuple) else key
            if key in store:
                raise PluginError(f"{what} {label!r} is registered twice: by plugin "
                                  f"{provider[(what, label)]!r} and by plugin {plugin_name!r}")
            store[key] = item
            provider[(what, label)] = plugin_name
        return register

    hooks = (("phase", pm.hook.poroframe_register_phases, phases, lambda p: p.name),
             ("law", pm.hook.poroframe_register_laws, laws, lambda l: (l.kind, l.name)),
             ("geometry", pm.hook.poroframe_register_geometries, geometries, lambda g: g.name),
             ("target", pm.hook.poroframe_register_targets, targets, lambda t: t.name),
             ("command", pm.hook.poroframe_register_commands, commands, lambda c: c.name))
    for what, hook, store, key_of in hooks:
        for impl in hook.get_hookimpls():
            impl.function(register=registrar(what, store, key_of, impl.plugin_name))
    return Registry(MappingProxyType(phases), MappingProxyType(laws), MappingProxyType(geometries),
                    MappingProxyType(provider), _plugin_versions(pm), MappingProxyType(targets),
                    MappingProxyType(commands))


def load_registry(extra_plugins: Iterable[Any] = ()) -> Registry:
    """Shortcut: a fresh plugin manager's registry."""
    return collect(make_plugin_manager(extra_plugins))
