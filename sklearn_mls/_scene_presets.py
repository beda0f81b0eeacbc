"""The scene segmentation presets, importable without the estimators.

:func:`~sklearn_mls._scene.make_scene_segmenter` (which re-exports these)
picks its connected-component parameters here; the command line reads them
to build its help, which must not import scikit-learn or numba.
"""

__all__ = ["AIRBORNE_DENSITY", "SEGMENTATION_PRESETS"]

#: Points per square metre (over the bounding box) below which ``"auto"``
#: takes a scan as airborne.
AIRBORNE_DENSITY = 50.0
#: Connected-component parameters of each preset (metres).
SEGMENTATION_PRESETS = {
    # mobile lidar: dense, side-on (the segmenter's own defaults)
    "mobile": dict(max_distance=0.2, min_points=500, max_extent=30.0, refine=True),
    # airborne: ~1-20 points/m2, top-down
    "airborne": dict(max_distance=1.5, min_points=30, max_extent=60.0, refine=False),
}
