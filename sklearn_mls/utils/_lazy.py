"""Lazy package namespaces: public names loaded from private modules on first use."""

from __future__ import annotations

from importlib import import_module

__all__ = ["lazy_attributes"]


def lazy_attributes(package, namespace, lazy):
    """``__getattr__`` and ``__dir__`` of a package that loads names lazily.

    Parameters
    ----------
    package : str
        The package's ``__name__`` (relative module names resolve against it).
    namespace : dict
        The package's ``globals()``; a loaded name is stored there, so the
        module is imported once.
    lazy : dict of str to str
        Public name -> relative module that defines it.

    Returns
    -------
    getattr_, dir_ : callable
        The package's ``__getattr__`` and ``__dir__`` (its own names and
        ``__all__``).
    """

    def getattr_(name):
        if name in lazy:
            value = getattr(import_module(lazy[name], package), name)
            namespace[name] = value
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def dir_():
        return sorted(set(namespace) | set(namespace["__all__"]))

    return getattr_, dir_
