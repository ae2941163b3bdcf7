"""Makes `robosuite.make("Palletize", ...)` work after `import pallet_suite`, without importing robosuite.

Measured (2 cores, warm disk cache): `import pallet_suite` ~0.17 s; `import robosuite` ~0.85 s more
(numba, controllers, every robot model). Importing robosuite eagerly would make the CLI, the
teleport env and every training worker pay that for nothing, so registration is lazy:

- if robosuite is already imported, `Palletize` is registered now;
- otherwise an import hook waits for robosuite to be loaded and registers right after it.

What is registered is a factory that imports the task module on the first `robosuite.make("Palletize")`
(the class then registers itself through robosuite's `EnvMeta`, replacing the factory). The task module
is never imported while robosuite itself loads: robosuite may be loaded by one of the task's own
models (`import pallet_suite.arm.models` first), which the task module imports in turn.

The hook stays in `sys.meta_path` until robosuite has actually been executed: a bare
`importlib.util.find_spec("robosuite")` (which asks the hook but loads nothing) must not use it up.
"""
from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys

TASK_MODULE = "pallet_suite.arm.environments.palletize"
TASK = "Palletize"


def _make_palletize(*args, **kwargs):
    """`robosuite.make("Palletize", ...)` before the task module was imported: import it, then make the task."""
    return getattr(importlib.import_module(TASK_MODULE), TASK)(*args, **kwargs)


def _register_now() -> None:
    from robosuite.environments.base import REGISTERED_ENVS

    REGISTERED_ENVS.setdefault(TASK, _make_palletize)


class _RegisterAfterLoad(importlib.abc.Loader):
    """Wraps robosuite's own loader: executes the module, then retires the hook and registers the task."""

    def __init__(self, loader: importlib.abc.Loader) -> None:
        self.loader = loader

    def __getattr__(self, name: str):
        # Everything else (resource readers, get_source, is_package, ...) is robosuite's loader's.
        return getattr(self.loader, name)

    def create_module(self, spec):
        return self.loader.create_module(spec)

    def exec_module(self, module) -> None:
        self.loader.exec_module(module)
        sys.meta_path[:] = [f for f in sys.meta_path if not isinstance(f, _RobosuiteHook)]
        _register_now()


class _RobosuiteHook(importlib.abc.MetaPathFinder):
    """Finds `robosuite` through the normal path machinery and wraps its loader."""

    def find_spec(self, fullname, path, target=None):
        if fullname != "robosuite":
            return None
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        if spec is None or spec.loader is None:
            return None
        spec.loader = _RegisterAfterLoad(spec.loader)
        return spec


def register_robosuite_task() -> None:
    """Register `Palletize` with robosuite now if it is imported, else right after it is first loaded."""
    if "robosuite" in sys.modules:
        _register_now()
    elif importlib.machinery.PathFinder.find_spec("robosuite") is not None and \
            not any(isinstance(f, _RobosuiteHook) for f in sys.meta_path):
        sys.meta_path.insert(0, _RobosuiteHook())
