"""Shared test configuration: hypothesis profiles.

- ``ci``: used when the environment variable ``CI`` is set (as ``.ci/run`` does): a reduced
  number of examples, no deadline (the machines are shared and noisy), failing examples printed
  as reproduction blobs.
- ``dev``: the default for local runs, a few more examples.
- ``thorough``: many examples, for a long local run (``HYPOTHESIS_PROFILE=thorough``).
- ``derandomized``: the same examples every run, for reproducing a report.

Fixture ``raster_config``: a context manager that sets the rasterizer's internal choices
(which triangles take the dense-box kernel, bands, chunk size, sparse fill, threads), so that
tests can run every code path on the same input and compare.
"""

import contextlib
import os

import pytest
from hypothesis import HealthCheck, settings

from ssao_ref import raster

settings.register_profile(
    "ci",
    max_examples=25,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("dev", max_examples=50, deadline=None)
settings.register_profile("thorough", max_examples=500, deadline=None)
settings.register_profile("derandomized", max_examples=50, deadline=None, derandomize=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev"))


#: Named settings of the rasterizer's internal choices (module constants of ssao_ref.raster).
RASTER_CONFIGS = {
    "default": {},
    "fragments": {"_DENSE_MIN_PIXELS": 2**62},  # every triangle as a list of fragments
    "dense": {"_DENSE_MIN_PIXELS": 1},  # every triangle as dense boxes in bands
    "dense-rows-1": {"_DENSE_MIN_PIXELS": 1, "_DENSE_ROWS": 1},
    "dense-rows-64": {"_DENSE_MIN_PIXELS": 64, "_DENSE_ROWS": 64},
    "tiny-chunks": {"_CHUNK_CANDIDATES": 16},  # many units; boxes larger than a chunk
    "dense-fill": {"_SPARSE_FILL": 0.0},  # normals and positions by the dense fill only
    "sparse-fill": {"_SPARSE_FILL": 2.0},  # ... by the NaN fill and scatter only
    "one-thread": {"_THREADS": 1},
    "two-threads": {"_THREADS": 2, "_THREAD_MIN_FACES": 0},  # even for small meshes
}


@contextlib.contextmanager
def _raster_config(name: str):
    changes = RASTER_CONFIGS[name]
    saved = {key: getattr(raster, key) for key in changes}
    try:
        for key, value in changes.items():
            setattr(raster, key, value)
        yield
    finally:
        for key, value in saved.items():
            setattr(raster, key, value)


@pytest.fixture(scope="session")
def raster_config():
    """``with raster_config(name):`` runs the rasterizer with the settings RASTER_CONFIGS[name]."""
    return _raster_config
