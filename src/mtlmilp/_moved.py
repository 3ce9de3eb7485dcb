"""The old import paths of modules that moved, kept for one release (a ``DeprecationWarning`` names the new one).

``import mtlmilp.solvers.result`` gives the module ``mtlmilp.result`` itself (one module object, so
``isinstance`` and monkeypatching see the same classes).  The old files are gone, not left as shims,
so that edits made on other branches to an old path follow the file to its new place (git's rename
detection pairs a deleted path with an added one).
"""

from __future__ import annotations

import importlib
import sys
import warnings
from importlib.abc import Loader
from importlib.machinery import ModuleSpec

#: Old dotted path -> the module it is now.
MOVED: dict[str, str] = {
    "mtlmilp.solvers.result": "mtlmilp.result",
    "mtlmilp.solvers.scaling": "mtlmilp.reductions.scaling",
    "mtlmilp.encoding.instances": "mtlmilp.logic.instances",
    "mtlmilp.encoding.bounds": "mtlmilp.logic.bounds",
}

#: Old dotted path -> the modules its names went to (split in two): the old path is a module that
#: forwards every name to the first of them that has it.
SPLIT: dict[str, tuple[str, ...]] = {
    "mtlmilp.solvers.diagnose": ("mtlmilp.diagnose", "mtlmilp.solvers.explain"),
}


class _Alias(Loader):
    """Loader that hands out the module at the new path under the old name."""

    def __init__(self, target: str) -> None:
        self.target = target
        self.own_spec: ModuleSpec | None = None

    def create_module(self, spec: ModuleSpec):
        warnings.warn(f"`{spec.name}` moved to `{self.target}`; the old path goes in the next release",
                      DeprecationWarning, stacklevel=2)
        module = importlib.import_module(self.target)
        self.own_spec = module.__spec__  # the import system sets the old name's spec on it next
        return module

    def exec_module(self, module) -> None:
        """Nothing to run (the module was executed at its new path); give it back its own spec."""
        module.__spec__ = self.own_spec


class _Forward(Loader):
    """Loader of a module that forwards its names to the modules a split one went to."""

    def __init__(self, targets: tuple[str, ...]) -> None:
        self.targets = targets

    def create_module(self, spec: ModuleSpec):
        warnings.warn(f"`{spec.name}` was split into {', '.join(f'`{t}`' for t in self.targets)}; the old path "
                      "goes in the next release", DeprecationWarning, stacklevel=2)
        return None  # a plain module, filled by exec_module

    def exec_module(self, module) -> None:
        targets = self.targets

        def forward(name: str):
            for target in targets:
                found = getattr(importlib.import_module(target), name, _MISSING)
                if found is not _MISSING:
                    return found
            raise AttributeError(f"module {module.__name__!r} has no attribute {name!r}")

        module.__getattr__ = forward


_MISSING = object()


class MovedModules:
    """A ``sys.meta_path`` finder for :data:`MOVED` (asked last, so a real file always wins)."""

    @staticmethod
    def find_spec(name: str, path=None, target=None) -> ModuleSpec | None:
        if name in MOVED:
            return ModuleSpec(name, _Alias(MOVED[name]))
        if name in SPLIT:
            return ModuleSpec(name, _Forward(SPLIT[name]))
        return None


def install() -> None:
    """Add :class:`MovedModules` to ``sys.meta_path`` once."""
    if not any(isinstance(f, MovedModules) or f is MovedModules for f in sys.meta_path):
        sys.meta_path.append(MovedModules)
