"""Specifications: each kernel as plain per-pixel code in the papers' names.

The fast kernels (:mod:`ssao_ref.methods`, :mod:`ssao_ref.reference`) are schedules of these
definitions: vectorized, chunked, with shared work arrays. A specification is the readable
statement a reader holds against the lecture's slides and the papers: one pixel at a time, no
vectorization tricks, no shared buffers, each deviation from the slides in its own named,
documented function. ``tests/spec/`` proves every fast kernel equal to its specification at
every pixel of the built-in scenes (small sizes) and of generated G-buffers.
"""
