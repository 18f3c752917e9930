"""The render graph: its machinery (:mod:`~ssao_ref.pipeline.graph`) and the built-in stages (:mod:`~ssao_ref.pipeline.stages`)."""
