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
    # PR01: Parameters {'seed', 'steps', 'layer', 'radius', 'jitter', 'sample_layers', 'sampling', 'directions', 'attenuation', 'max_radius_px', 'angle_bias_deg'} not documented
    r"^ssao_ref\.HBAOParams$",
    # PR01: Parameters {'slices', 'radius_multiplier', 'step_noise', 'layer', 'jitter', 'max_radius_px', 'normal_length_lerp', 'slice_angles', 'sample_distribution_power', 'variant', 'centre_depth_scale', 'seed', 'steps', 'snap_samples', 'radius', 'final_value_power', 'min_skip_px', 'small_radius_fade', 'falloff_range'} not documented
    r"^ssao_ref\.methods\.gtao\.GTAOParams$",
    # PR01: Parameters {'occlusion', 'bent_normal'} not documented
    r"^ssao_ref\.methods\.gtao\.GTAOResult$",
    # PR01: Parameters {'seed', 'steps', 'layer', 'radius', 'jitter', 'sample_layers', 'sampling', 'directions', 'attenuation', 'max_radius_px', 'angle_bias_deg'} not documented
    r"^ssao_ref\.methods\.hbao\.HBAOParams$",
    # PR01: Parameters {'dual_thresholds', 'scenes', 'reference_repeats', 'guard_band_px', 'quick', 'base_level', 'target_stderr', 'layers', 'hbao_plus_grid', 'bias_deg', 'gtao_grid', 'blur_radii', 'blur_levels', 'grid', 'size', 'reference_samples', 'attenuation', 'repeats'} not documented
    r"^ssao_ref\.study\.run\.Plan$",
    # PR01: Parameters {'mesh', 'candidate', 'hf', 'covered', 'limit'} not documented
    r"^ssao_ref\.study\.run\.error_split$",
    # PR01: Parameters {'family', 'attenuation'} not documented
    r"^ssao_ref\.study\.run\.estimand$",
    # PR01: Parameters {'study'} not documented
    r"^ssao_ref\.study\.run\.knob_effects$",
    # PR01: Parameters {'folder'} not documented
    r"^ssao_ref\.study\.run\.load_study$",
    # PR01: Parameters {'argv'} not documented
    r"^ssao_ref\.study\.run\.main$",
    # PR01: Parameters {'**changes'} not documented
    r"^ssao_ref\.study\.run\.plan$",
    # PR01: Parameters {'**changes'} not documented
    r"^ssao_ref\.study\.run\.quick_plan$",
    # PR01: Parameters {'figures', 'out', 'study'} not documented
    r"^ssao_ref\.study\.run\.write_outputs$",
}

#: Warnings the build drops: ``(location regex, message regex, the fix)``. The location is
#: the ``path:line`` Sphinx prints (for a docstring, ``docstring of dotted.name``).
KNOWN_WARNINGS: list[tuple[str, str, str]] = [
    ('docstring\\ of\\ ssao_ref\\.methods\\.hbao\\.rotation_tile:',
     'Unknown\\ target\\ name:\\ "1"\\.',
     'ssao_ref.methods.hbao.rotation_tile: cites [1]_ without a matching References entry in the same docstring: add it (numpydoc resolves citations per docstring)'),
    ('docstring\\ of\\ ssao_ref\\.methods\\.hbao:',
     'Unknown\\ target\\ name:\\ "1"\\.',
     'ssao_ref.methods.hbao: cites [1]_ without a matching References entry in the same docstring: add it (numpydoc resolves citations per docstring)'),
    ('api/ssao_ref\\.methods\\.gtao\\.rst:\\d+',
     'Citation \\[R[0-9a-f]+-\\d+\\] is not referenced\\.',
     "ssao_ref.methods.gtao: the module docstring's References entry is never cited: cite it with [1]_ where the text uses it"),
    ('docstring\\ of\\ ssao_ref\\.methods\\.gtao\\.gtao:',
     'py:data\\ reference\\ target\\ not\\ found:\\ CHUNK',
     "ssao_ref.methods.gtao.gtao: refers to CHUNK, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``CHUNK``"),
    ('docstring\\ of\\ ssao_ref\\.methods\\.hbao\\.hbao:',
     'py:data\\ reference\\ target\\ not\\ found:\\ BLOCK',
     "ssao_ref.methods.hbao.hbao: refers to BLOCK, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``BLOCK``"),
    ('docstring\\ of\\ ssao_ref\\.methods\\.hbao\\.hbao:',
     'py:data\\ reference\\ target\\ not\\ found:\\ GATHERED_STEPS',
     "ssao_ref.methods.hbao.hbao: refers to GATHERED_STEPS, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``GATHERED_STEPS``"),
    ('docstring\\ of\\ ssao_ref\\.study\\.run\\.estimand:',
     'py:data\\ reference\\ target\\ not\\ found:\\ RADIUS',
     "ssao_ref.study.run.estimand: refers to RADIUS, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``RADIUS``"),
    ('docstring\\ of\\ ssao_ref\\.study\\.run\\.quick_plan:',
     'py:data\\ reference\\ target\\ not\\ found:\\ QUICK_TARGET_STDERR',
     "ssao_ref.study.run.quick_plan: refers to QUICK_TARGET_STDERR, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``QUICK_TARGET_STDERR``"),
    ('docstring\\ of\\ ssao_ref\\.study\\.run:',
     'py:data\\ reference\\ target\\ not\\ found:\\ TARGET_STDERR',
     "ssao_ref.study.run: refers to TARGET_STDERR, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``TARGET_STDERR``"),
    ('docstring\\ of\\ ssao_ref\\.study\\.run:',
     'py:data\\ reference\\ target\\ not\\ found:\\ QUICK_TARGET_STDERR',
     "ssao_ref.study.run: refers to QUICK_TARGET_STDERR, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``QUICK_TARGET_STDERR``"),
    ('docstring\\ of\\ ssao_ref\\.study\\.run:',
     'py:data\\ reference\\ target\\ not\\ found:\\ REFERENCE_SAMPLES_CAP',
     "ssao_ref.study.run: refers to REFERENCE_SAMPLES_CAP, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``REFERENCE_SAMPLES_CAP``"),
    ('docstring\\ of\\ ssao_ref\\.study\\.run:',
     'py:data\\ reference\\ target\\ not\\ found:\\ LIMIT_LEVEL',
     "ssao_ref.study.run: refers to LIMIT_LEVEL, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``LIMIT_LEVEL``"),
    ('docstring\\ of\\ ssao_ref\\.study\\.run:',
     'py:data\\ reference\\ target\\ not\\ found:\\ LIMIT_CHECK_LEVEL',
     "ssao_ref.study.run: refers to LIMIT_CHECK_LEVEL, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``LIMIT_CHECK_LEVEL``"),
    ('docstring\\ of\\ ssao_ref\\.study\\.run:',
     'py:data\\ reference\\ target\\ not\\ found:\\ LIMIT_BOUND',
     "ssao_ref.study.run: refers to LIMIT_BOUND, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``LIMIT_BOUND``"),
    ('docstring\\ of\\ ssao_ref\\.study\\.run:',
     'py:data\\ reference\\ target\\ not\\ found:\\ MULTILAYER_LIMIT_LEVEL',
     "ssao_ref.study.run: refers to MULTILAYER_LIMIT_LEVEL, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``MULTILAYER_LIMIT_LEVEL``"),
    ('api/ssao_ref\\.study\\.run\\.rst:\\d+:<autosummary>',
     'py:data\\ reference\\ target\\ not\\ found:\\ RADIUS',
     "ssao_ref.study.run (autosummary summary lines): refers to RADIUS, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``RADIUS``"),
]
