"""User plugins: modules imported for what they register (filter methods, barriers, motions).

A plugin is a dotted module name (``mypkg.methods``, found on ``sys.path``) or a path to a
``.py`` file; importing it runs its registrations, e.g.
:func:`~zcbf_gym.control.methods.register_filter_method`. ``zcbf-gym ... --plugin MODULE``
calls :func:`load_plugins` before it reads any method name, and the evaluation's worker
processes import the same plugins (:func:`loaded_plugins`) before they run an episode.
Loading is idempotent: a module already imported is not run again.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Iterable
from pathlib import Path
from types import ModuleType

__all__ = ["PluginError", "load_plugin", "load_plugins", "loaded_plugins"]

_LOADED: list[str] = []


class PluginError(ImportError):
    """A plugin could not be found or raised while being imported (the message says which)."""


def _is_path(spec: str) -> bool:
    return spec.endswith(".py") or "/" in spec or "\\" in spec


def _load_file(path: Path) -> ModuleType:
    for module in list(sys.modules.values()):  # imported before, by name or by path
        file = getattr(module, "__file__", None)
        if file and Path(file).resolve() == path:
            return module
    if not path.is_file():
        raise PluginError(f"plugin file {str(path)!r} does not exist")
    name = "zcbf_gym_plugin_" + "".join(c if c.isalnum() else "_" for c in str(path))
    loader_spec = importlib.util.spec_from_file_location(name, path)
    if loader_spec is None or loader_spec.loader is None:
        raise PluginError(f"plugin file {str(path)!r} is not a Python module")
    module = importlib.util.module_from_spec(loader_spec)
    sys.modules[name] = module  # before running it: its classes must find their module
    try:
        loader_spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def _worker_spec(spec: str, module: ModuleType) -> str:
    """How a worker process finds the plugin: its file, absolute, where it is one module
    (a worker, e.g. Ray's, need not share this process's ``sys.path``, on which a dotted
    name was found), else (a package) the dotted name."""
    file = getattr(module, "__file__", None)
    if file and Path(file).name != "__init__.py":
        return str(Path(file).resolve())
    return spec


def load_plugin(spec: str) -> ModuleType:
    """Import the plugin ``spec`` (a dotted module name or a ``.py`` path) and remember it.

    Raises:
        TypeError: ``spec`` is not a string.
        PluginError: the module is not found or its import raised (chained).
    """
    if not isinstance(spec, str):
        raise TypeError(f"plugin must be a module name or a .py path, got {spec!r}")
    try:
        module = (
            _load_file(Path(spec).resolve()) if _is_path(spec) else importlib.import_module(spec)
        )
    except PluginError:
        raise
    except Exception as error:
        raise PluginError(f"{type(error).__name__}: {error}") from error
    key = _worker_spec(spec, module)
    if key not in _LOADED:
        _LOADED.append(key)
    return module


def load_plugins(specs: Iterable[str]) -> list[ModuleType]:
    """:func:`load_plugin` for each, in order."""
    return [load_plugin(spec) for spec in specs]


def loaded_plugins() -> tuple[str, ...]:
    """The plugins loaded in this process (file paths absolute), for worker processes."""
    return tuple(_LOADED)
