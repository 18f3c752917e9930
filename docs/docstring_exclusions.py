"""Objects exempt from the numpydoc checks of ``conf.py``, and warnings the build drops.

Each entry is a docstring defect in ``ssao_ref`` with the fix it needs (the docs do not edit the
package). Remove an entry when its docstring is fixed (the build says which entries no warning
needs any more); never add one to make a new object pass: a new object with the same gap
fails the build.
"""

#: Full dotted names (regular expressions, anchored) exempt from
#: ``numpydoc_validation_checks``; the comment says what is missing.
NUMPYDOC_EXCLUDE: set[str] = {
    # PR01 (alias): autodoc documents HBAOLimit as "alias of MethodLimit" and validates that line
    # against the class signature (MethodLimit's own docstring is complete): needs conf.py to
    # skip aliases in validation, or the alias documented as data
    r"^ssao_ref\.oracle\.verdict\.HBAOLimit$",
    # PR01 (alias): as HBAOLimit, for HBAOSpread = MethodSpread
    r"^ssao_ref\.oracle\.verdict\.HBAOSpread$",
    # PR01: Parameters {'slices', 'radius_multiplier', 'step_noise', 'layer', 'jitter', 'max_radius_px', 'normal_length_lerp', 'slice_angles', 'sample_distribution_power', 'variant', 'centre_depth_scale', 'seed', 'steps', 'snap_samples', 'radius', 'final_value_power', 'min_skip_px', 'small_radius_fade', 'falloff_range'} not documented
    r"^ssao_ref\.GTAOParams$",
    # PR01: Parameters {'occlusion', 'bent_normal'} not documented
    r"^ssao_ref\.GTAOResult$",
    # PR01: Parameters {'slices', 'radius_multiplier', 'step_noise', 'layer', 'jitter', 'max_radius_px', 'normal_length_lerp', 'slice_angles', 'sample_distribution_power', 'variant', 'centre_depth_scale', 'seed', 'steps', 'snap_samples', 'radius', 'final_value_power', 'min_skip_px', 'small_radius_fade', 'falloff_range'} not documented
    r"^ssao_ref\.methods\.gtao\.GTAOParams$",
    # PR01: Parameters {'occlusion', 'bent_normal'} not documented
    r"^ssao_ref\.methods\.gtao\.GTAOResult$",
}

#: Warnings the build drops: ``(location regex, message regex, the fix)``. The location is
#: the ``path:line`` Sphinx prints (for a docstring, ``docstring of dotted.name``).
KNOWN_WARNINGS: list[tuple[str, str, str]] = [
    ('api/ssao_ref\\.methods\\.gtao\\.rst:\\d+',
     'Citation \\[R[0-9a-f]+-\\d+\\] is not referenced\\.',
     "ssao_ref.methods.gtao: the module docstring's References entry is never cited: cite it with [1]_ where the text uses it"),
    ('docstring\\ of\\ ssao_ref\\.methods\\.gtao\\.gtao:',
     'py:data\\ reference\\ target\\ not\\ found:\\ CHUNK',
     "ssao_ref.methods.gtao.gtao: refers to CHUNK, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``CHUNK``"),
]
