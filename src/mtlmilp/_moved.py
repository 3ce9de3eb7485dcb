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
from importlib.machinery import ModuleSpec

#: Old dotted path -> the module it is now.
MOVED: dict[str, str] = {
    "mtlmilp.solvers.result": "mtlmilp.result",
    "mtlmilp.solvers.diagnose": "mtlmilp.diagnose",
    "mtlmilp.solvers.scaling": "mtlmilp.reductions.scaling",
    "mtlmilp.encoding.instances": "mtlmilp.logic.instances",
    "mtlmilp.encoding.bounds": "mtlmilp.logic.bounds",
}


class _Alias:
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


class MovedModules:
    """A ``sys.meta_path`` finder for :data:`MOVED` (asked last, so a real file always wins)."""

    @staticmethod
    def find_spec(name: str, path=None, target=None) -> ModuleSpec | None:
        new = MOVED.get(name)
        return None if new is None else ModuleSpec(name, _Alias(new))


def install() -> None:
    """Add :class:`MovedModules` to ``sys.meta_path`` once."""
    if not any(isinstance(f, MovedModules) or f is MovedModules for f in sys.meta_path):
        sys.meta_path.append(MovedModules)
