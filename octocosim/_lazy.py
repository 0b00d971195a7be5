"""Names of a package imported from their modules on first use, so importing the package stays fast."""

from __future__ import annotations

import importlib

__all__ = ["lazy_names"]


def lazy_names(package: str, where: dict[str, str]):
    """Module ``__getattr__`` and ``__dir__`` for `package` that import each name of `where` on first use.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    where : dict
        Name to the submodule (relative to `package`) that defines it.

    Examples
    --------
    >>> getattr_, dir_ = lazy_names("octocosim", {"area_error": "grasp.metrics"})
    >>> getattr_("area_error").__module__
    'octocosim.grasp.metrics'
    """
    def __getattr__(name: str):
        if name in where:
            module = importlib.import_module(f"{package}.{where[name]}")
            value = getattr(module, name)
            setattr(importlib.import_module(package), name, value)
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__():
        return sorted(set(vars(importlib.import_module(package))) | set(where))

    return __getattr__, __dir__
