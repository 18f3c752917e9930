"""The depth-peeling rasterizer and G-buffers (:func:`ssao_ref.rasterize`, :class:`GBuffer`, G-buffers from others' depth)."""
