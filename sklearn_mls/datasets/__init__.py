"""Datasets: the simulated scanner, object-collection loaders, scene IO.

Names load lazily from their private modules on first access.
"""

from ..utils._lazy import lazy_attributes

# public name -> private module that defines it
_LAZY = {
    # simulated mobile-lidar scanner
    "make_street_objects": "._simulate",
    "make_street_scene": "._sim_scene",
    "CLASSES": "._simulate",
    "OTHER": "._simulate",
    "SensorProfile": "._simulate",
    "get_sensor": "._simulate",
    # scene IO
    "read_las": "._io",
    "write_las": "._io",
    "LasWriter": "._io",
    "iter_las_chunks": "._io",
    "carried_dimensions": "._io",
    "read_xyz": "._io",
    "write_xyz": "._io",
    "PointCloudFileError": "._io",
    "ASPRS_CLASSES": "._io",
    "USER_CLASS_CODES": "._io",
    "point_class_indices": "._las_classes",
    "segment_labels": "._las_classes",
    "linear_unit": "._las_layout",
    # object collections
    "load_object_folder": "._loaders",
    "detect_object_frame": "._loaders",
    "load_lidarnet": "._loaders",
    "load_dales_objects": "._loaders",
    "read_object_file": "._loaders",
    "get_data_home": "._loaders",
    "load_sydney_urban_objects": "._sydney",
    "fetch_sydney_urban_objects": "._sydney",
    "read_sydney_bin": "._sydney_format",
    "read_sydney_csv": "._sydney_format",
    # real street scans with per-point labels
    "read_kitti_bin": "._street",
    "read_kitti_calib": "._street",
    "read_kitti_labels": "._street",
    "load_semantickitti_frame": "._street",
    "load_kitti_object_scan": "._street",
    "load_av2_sweep": "._street",
    "read_scan": "._street",
    "SCAN_FORMATS": "._street",
    "SEMANTICKITTI_CLASSES": "._street",
    "SEMANTICKITTI_VEHICLES": "._street",
    "KITTI_VEHICLES": "._street",
    "AV2_CATEGORIES": "._street",
    "AV2_VEHICLES": "._street",
}

__all__ = sorted(_LAZY)

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY)
