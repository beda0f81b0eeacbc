"""sklearn_mls: classify objects in mobile-lidar street scans with few labels.

Public estimators and containers are importable from here. Importing the
package is cheap (heavy modules such as the torch-based ``deep`` estimators load
on first access) and changes no global configuration: metadata routing stays
as the user set it.
"""

from ._domain import UNLABELED, UNLABELED_STR, TransferLearningWarning
from ._persist import ModelFileError, load_model, read_model_header, save_model
from ._segments import RaggedArray, SegmentArray, check_segments, segment_geometry
from ._version import __version__
from .utils._lazy import lazy_attributes

# public name -> private module that defines it (loaded on first access)
_LAZY = {
    "GlobalShapeFeatures": "._shape",
    "SegmentFeatures": "._segment_features",
    "PFHExtractor": "._pfh",
    "estimate_normals": "._normals",
    "BagOfFeaturesEncoder": "._bof",
    "TwoStepHierarchicalClassifier": "._hierarchical",
    "VoxelGridTransformer": "._voxel",
    "VoxNetFeaturizer": ".deep",
    "CDANClassifier": ".deep",
    "MultiClassTrAdaBoostClassifier": "._tradaboost",
    "OpenSetClassifier": "._open_set",
    "classify_segments": "._open_set",
    "DomainAdaptiveClassifier": "._domain_adaptive",
    "GroundFilter": "._ground",
    "ConnectedComponentSegmenter": "._components",
    "SceneSegmenter": "._scene",
    "make_scene_segmenter": "._scene",
}

__all__ = [
    "UNLABELED",
    "UNLABELED_STR",
    "RaggedArray",
    "SegmentArray",
    "TransferLearningWarning",
    "__version__",
    "ModelFileError",
    "check_segments",
    "segment_geometry",
    "load_model",
    "read_model_header",
    "save_model",
    *sorted(_LAZY),
]

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY)
