"""The ray-traced reference: the estimands (:func:`ssao_ref.reference_ao`), ray origins, ray generation, the Embree engine, the height field."""
