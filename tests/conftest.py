"""Shared test configuration: hypothesis profiles.

- ``ci``: used when the environment variable ``CI`` is set (as ``.ci/run`` does): a reduced
  number of examples, no deadline (the machines are shared and noisy), failing examples printed
  as reproduction blobs.
- ``dev``: the default for local runs, a few more examples.
- ``thorough``: many examples, for a long local run (``HYPOTHESIS_PROFILE=thorough``).
- ``derandomized``: the same examples every run, for reproducing a report.

``RASTER_TUNINGS``: named :class:`ssao_ref.raster.rasterizer.RasterTuning` objects (which triangles take
the dense-box kernel, bands, chunk size, sparse fill, threads), passed as
``rasterize(..., tuning=...)`` so that tests can run every code path on the same input and
compare.
"""

import os

from hypothesis import HealthCheck, settings

from ssao_ref.raster.rasterizer import RasterTuning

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


#: Named settings of the rasterizer's internal choices, one RasterTuning each: every code path
#: on the same input, so that tests can compare them.
RASTER_TUNINGS = {
    "default": RasterTuning(),
    "fragments": RasterTuning(dense_min_pixels=2**62),  # every triangle as a list of fragments
    "dense": RasterTuning(dense_min_pixels=1),  # every triangle as dense boxes in bands
    "dense-rows-1": RasterTuning(dense_min_pixels=1, dense_rows=1),
    "dense-rows-64": RasterTuning(dense_min_pixels=64, dense_rows=64),
    "tiny-chunks": RasterTuning(chunk_candidates=16),  # many units; boxes larger than a chunk
    "own-classes": RasterTuning(merge_candidates=0),  # every size class stamped on its own
    "few-classes": RasterTuning(merge_candidates=2**62),  # every class into an enclosing one
    "dense-fill": RasterTuning(sparse_fill=0.0),  # normals and positions by the dense fill only
    "sparse-fill": RasterTuning(sparse_fill=2.0),  # ... by the NaN fill and scatter only
    "one-thread": RasterTuning(threads=1),
    "two-threads": RasterTuning(threads=2, thread_min_faces=0),  # even for small meshes
}
