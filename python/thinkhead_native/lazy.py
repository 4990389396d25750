"""Re-exports loaded on first use (PEP 562), shared by the package root and the split subpackages.

A command (`python -m thinkhead_native.X`) then reaches its `main_guard` before numpy, scipy and
the C++ core are imported, so that Ctrl-C while they load is one line.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable


def lazy_exports(package: str, table: dict[str, str], namespace: dict) -> tuple[Callable, Callable]:
    """(`__getattr__`, `__dir__`) for `package` whose public names live in the modules of `table`
    ({name: relative module}); a name is imported once and then kept in `namespace` (its globals)."""

    def __getattr__(name: str):
        module = table.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module, package), name)
        namespace[name] = value
        return value

    def __dir__():
        return sorted(set(namespace) | set(table))

    return __getattr__, __dir__
