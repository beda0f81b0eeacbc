"""Deep estimators (torch + skorch): VoxNet and CDAN.

Loss, torch modules, net classes and data loaders live in separate modules
(skada's ``deep`` layout); this namespace re-exports the public ones, loading
torch only on first access.
"""

from ..utils._lazy import lazy_attributes

_LAZY = {
    "VoxNetModule": "._modules",
    "VoxNetFeatures": "._modules",
    "VoxNetFeaturizer": "._voxnet",
    "CDANClassifier": "._cdan",
    "MLPFeatures": "._layers",
}

__all__ = sorted(_LAZY)

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY)
