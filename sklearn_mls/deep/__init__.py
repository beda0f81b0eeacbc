"""Deep estimators (torch + skorch): VoxNet and CDAN.

Loss, torch modules, net classes and data loaders live in separate modules
(skada's ``deep`` layout); this namespace re-exports the public ones, loading
torch only on first access.
"""

from importlib import import_module

_LAZY = {
    "VoxNetModule": "._modules",
    "VoxNetFeatures": "._modules",
    "VoxNetFeaturizer": "._voxnet",
    "CDANClassifier": "._cdan",
    "MLPFeatures": "._layers",
}

__all__ = sorted(_LAZY)


def __getattr__(name):
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
