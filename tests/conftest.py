"""Test-session settings and shared fixtures.

The suite runs as two pytest-xdist workers on two cores: each worker keeps
torch and OpenMP to one thread, so tiny torch batches do not thrash (they were
30x slower with two threads per worker on a loaded machine).
"""

import os

import numpy as np
import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")


def pytest_configure(config):
    try:
        import torch
    except ImportError:  # pragma: no cover - torch is a runtime requirement
        return
    torch.set_num_threads(1)


# a projected CRS in metres (UTM 10N), as OGC WKT 1
UTM10N_WKT = (
    'PROJCS["WGS 84 / UTM zone 10N",GEOGCS["WGS 84",DATUM["WGS_1984",'
    'SPHEROID["WGS 84",6378137,298.257223563]],PRIMEM["Greenwich",0],'
    'UNIT["degree",0.0174532925199433]],PROJECTION["Transverse_Mercator"],'
    'PARAMETER["latitude_of_origin",0],PARAMETER["central_meridian",-123],'
    'PARAMETER["scale_factor",0.9996],PARAMETER["false_easting",500000],'
    'PARAMETER["false_northing",0],UNIT["metre",1],AUTHORITY["EPSG","32610"]]'
)


@pytest.fixture
def las12_format3():
    """``make(path, points, seed=0)``: a LAS 1.2 point-format-3 file with RGB,
    intensity, GPS time, scan angle rank, a float extra dimension, a WKT CRS
    record and a foreign VLR; returns the dimensions written."""

    def make(path, points, seed=0):
        import laspy
        from laspy.vlrs.known import WktCoordinateSystemVlr

        rng = np.random.default_rng(seed)
        n = len(points)
        header = laspy.LasHeader(point_format=3, version="1.2")
        header.scales = [0.001, 0.001, 0.001]
        header.offsets = np.floor(points.min(axis=0))
        header.add_extra_dim(laspy.ExtraBytesParams("reflectance", np.float32))
        header.vlrs.append(WktCoordinateSystemVlr(UTM10N_WKT))
        header.vlrs.append(
            laspy.VLR(
                user_id="acme", record_id=7, description="notes", record_data=b"x"
            )
        )
        las = laspy.LasData(header)
        las.x, las.y, las.z = points[:, 0], points[:, 1], points[:, 2]
        dims = {
            "intensity": rng.integers(0, 65535, n).astype(np.uint16),
            "gps_time": np.sort(rng.uniform(1e5, 2e5, n)),
            "red": rng.integers(0, 65535, n).astype(np.uint16),
            "green": rng.integers(0, 65535, n).astype(np.uint16),
            "blue": rng.integers(0, 65535, n).astype(np.uint16),
            "scan_angle_rank": rng.integers(-30, 31, n).astype(np.int8),
            "user_data": rng.integers(0, 255, n).astype(np.uint8),
            "point_source_id": np.full(n, 17, dtype=np.uint16),
            "return_number": np.ones(n, dtype=np.uint8),
            "number_of_returns": np.ones(n, dtype=np.uint8),
            "reflectance": rng.normal(size=n).astype(np.float32),
        }
        for k, v in dims.items():
            las[k] = v
        las.classification = np.ones(n, dtype=np.uint8)
        las.write(str(path))
        return dims

    return make


@pytest.fixture
def las_records():
    """``records(path)``: a LAS file's laspy header and its VLRs as
    ``(user_id, record_id, description, bytes)``, without the records laspy
    rebuilds itself (LAZ and extra-bytes descriptions)."""

    def records(path):
        import laspy

        with laspy.open(path) as f:
            h = f.header
        rebuilt = ("LasZipVlr", "ExtraBytesVlr")
        return h, [
            (v.user_id, int(v.record_id), v.description, bytes(v.record_data_bytes()))
            for v in h.vlrs
            if type(v).__name__ not in rebuilt
        ]

    return records


@pytest.fixture(scope="session")
def cluster():
    """A ``dask.distributed`` cluster of two single-threaded worker processes."""
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        worker_dashboard_address=None,
    ) as c:
        yield c


@pytest.fixture
def failing_client(cluster):
    """A client of ``cluster`` whose workers fail to encode every piece of
    an output but the first (``RuntimeError("worker disk full")``), mended
    after the test."""
    distributed = pytest.importorskip("dask.distributed")

    def break_writing():  # run on each worker
        from sklearn_mls.datasets import _las_pieces

        encode = _las_pieces.__dict__.setdefault("_kept", _las_pieces.encode_piece)

        def failing(plan, start, stop, chunks):
            if start:
                raise RuntimeError("worker disk full")
            return encode(plan, start, stop, chunks)

        _las_pieces.encode_piece = failing

    def mend_writing():
        from sklearn_mls.datasets import _las_pieces

        _las_pieces.encode_piece = _las_pieces.__dict__.pop("_kept")

    with distributed.Client(cluster) as client:
        client.run(break_writing)
        try:
            yield client
        finally:
            client.run(mend_writing)
