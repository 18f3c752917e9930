"""Objects exempt from the numpydoc checks of ``conf.py``, and warnings the build drops.

Each entry is a docstring defect in ``ssao_ref`` with the fix it needs (the docs do not edit the
package). Remove an entry when its docstring is fixed (the build says which entries no warning
needs any more); never add one to make a new object pass: a new object with the same gap
fails the build.
"""

#: Full dotted names (regular expressions, anchored) exempt from
#: ``numpydoc_validation_checks``; the comment says what is missing.
NUMPYDOC_EXCLUDE: set[str] = {
    # PR01: Parameters {'reference_zero', 'mean_deg', 'rms_deg', 'p95_deg', 'pixels', 'angle_deg', 'max_deg', 'beyond_3se', 'candidate_zero', 'median_deg', 'bands'} not documented
    r"^ssao_ref\.BentComparison$",
    # PR01: Parameters {'sigma_spatial', 'radius', 'range', 'relative', 'window', 'separable', 'depth_threshold', 'sigma_range', 'border'} not documented
    r"^ssao_ref\.BlurParams$",
    # PR01: Parameters {'bias', 'orientation', 'max_abs', 'pixels', 'out_of_range_fraction', 'beyond_3se', 'flip_rmse_ratio', 'out_of_range', 'psnr', 'candidate_is', 'mae', 'above_1', 'below_0', 'rmse', 'bands', 'p95_abs'} not documented
    r"^ssao_ref\.Comparison$",
    # PR01: Parameters {'half_occlusion', 'seconds', 'occlusion', 'spread', 'upsampled', 'covered', 'recomputed'} not documented
    r"^ssao_ref\.DualResolution$",
    # PR01: Parameters {'seed', 'threshold', 'kernel', 'steps', 'radius', 'jitter', 'sampling', 'directions', 'angle_bias_deg', 'attenuation', 'max_radius_px', 'layers', 'guard_band'} not documented
    r"^ssao_ref\.DualResolutionParams$",
    # PR01: Parameters {'hbao', 'hbao_fast', 'gtao_fast', 'hbao_plus_fast', 'dual_resolution', 'dual_resolution_fast', 'x', 'hbao_plus', 'reference', 'reference_fast', 'multilayer', 'gtao', 'y', 'blur_fast', 'blur', 'multilayer_fast', 'params'} not documented
    r"^ssao_ref\.Explanation$",
    # PR01: Parameters {'max_abs', 'psnr', 'pixels', 'rmse', 'beyond_3se', 'bias', 'p95_abs', 'mae'} not documented
    r"^ssao_ref\.Figures$",
    # PR01: Parameters {'normal', 'position', 'depth', 'depth_error', 'camera', 'face'} not documented
    r"^ssao_ref\.GBuffer$",
    # PR01: Parameters {'guard_band', 'layers'} not documented
    r"^ssao_ref\.GBufferParams$",
    # PR01: Parameters {'slices', 'radius_multiplier', 'step_noise', 'layer', 'jitter', 'max_radius_px', 'normal_length_lerp', 'slice_angles', 'sample_distribution_power', 'variant', 'centre_depth_scale', 'seed', 'steps', 'snap_samples', 'radius', 'final_value_power', 'min_skip_px', 'small_radius_fade', 'falloff_range'} not documented
    r"^ssao_ref\.GTAOParams$",
    # PR01: Parameters {'occlusion', 'bent_normal'} not documented
    r"^ssao_ref\.GTAOResult$",
    # PR01: Parameters {'seed', 'steps', 'layer', 'radius', 'jitter', 'sample_layers', 'sampling', 'directions', 'attenuation', 'max_radius_px', 'angle_bias_deg'} not documented
    r"^ssao_ref\.HBAOParams$",
    # PR01: Parameters {'seed', 'steps', 'power', 'radius', 'jitter', 'layer', 'max_radius_px', 'directions', 'ndotv_bias'} not documented
    r"^ssao_ref\.HBAOPlusParams$",
    # PR01: Parameters {'rmse_change', 'steps', 'occlusion', 'error', 'tolerance', 'history', 'directions', 'method', 'params', 'converged'} not documented
    r"^ssao_ref\.MethodLimit$",
    # PR01: Parameters {'method', 'samples', 'seeds', 'mean', 'gbuffer', 'spread', 'params'} not documented
    r"^ssao_ref\.MethodSpread$",
    # PR01: Parameters {'bent_normal_stderr_deg', 'bent_normal', 'samples', 'stderr', 'mismatch', 'occlusion', 'depth_offset'} not documented
    r"^ssao_ref\.ReferenceAO$",
    # PR01: Parameters {'samples', 'seed', 'falloff', 'layer', 'radius', 'weighting', 'target', 'bent_normal', 'target_stderr'} not documented
    r"^ssao_ref\.ReferenceParams$",
    # PR01: Parameters {'values', 'report', 'arrays'} not documented
    r"^ssao_ref\.Result$",
    # PR01: Parameters {'mesh', 'description', 'effects', 'name', 'camera'} not documented
    r"^ssao_ref\.Scene$",
    # PR01: Parameters {'combine', 'doc', 'name', 'sees_all', 'outputs', 'run', 'needs', 'params'} not documented
    r"^ssao_ref\.Stage$",
    # PR01: Parameters {'outputs', 'seconds', 'name', 'params', 'details'} not documented
    r"^ssao_ref\.StageRun$",
    # PR01: Parameters {'orientation', 'quantisation_step', 'out_of_range_fraction', 'flip_rmse_ratio', 'seeds', 'out_of_range', 'beyond_mask', 'test_level', 'candidate_is', 'bias_critical', 'false_alarm', 'overall', 'fraction_critical', 'above_1', 'pixel_probability', 'below_0', 'allowance', 'method', 'bands', 'params', 'consistent'} not documented
    r"^ssao_ref\.Verdict$",
    # PR01: Parameters {'name'} not documented
    r"^ssao_ref\.builtin_scene$",
    # PR01: Parameters {'path'} not documented
    r"^ssao_ref\.load_scene$",
    # PR01: Parameters {'sigma_spatial', 'radius', 'range', 'relative', 'window', 'separable', 'depth_threshold', 'sigma_range', 'border'} not documented
    r"^ssao_ref\.methods\.bilateral\.BlurParams$",
    # PR01: Parameters {'half_occlusion', 'seconds', 'occlusion', 'spread', 'upsampled', 'covered', 'recomputed'} not documented
    r"^ssao_ref\.methods\.dual_resolution\.DualResolution$",
    # PR01: Parameters {'seed', 'threshold', 'kernel', 'steps', 'radius', 'jitter', 'sampling', 'directions', 'angle_bias_deg', 'attenuation', 'max_radius_px', 'layers', 'guard_band'} not documented
    r"^ssao_ref\.methods\.dual_resolution\.DualResolutionParams$",
    # PR01: Parameters {'slices', 'radius_multiplier', 'step_noise', 'layer', 'jitter', 'max_radius_px', 'normal_length_lerp', 'slice_angles', 'sample_distribution_power', 'variant', 'centre_depth_scale', 'seed', 'steps', 'snap_samples', 'radius', 'final_value_power', 'min_skip_px', 'small_radius_fade', 'falloff_range'} not documented
    r"^ssao_ref\.methods\.gtao\.GTAOParams$",
    # PR01: Parameters {'occlusion', 'bent_normal'} not documented
    r"^ssao_ref\.methods\.gtao\.GTAOResult$",
    # PR01: Parameters {'seed', 'steps', 'layer', 'radius', 'jitter', 'sample_layers', 'sampling', 'directions', 'attenuation', 'max_radius_px', 'angle_bias_deg'} not documented
    r"^ssao_ref\.methods\.hbao\.HBAOParams$",
    # PR01: Parameters {'exclude'} not documented
    r"^ssao_ref\.methods\.hbao_fields\.hbao_fields$",
    # PR01: Parameters {'base', 'exclude', 'doc', 'check', 'name', 'methods', 'own', 'module'} not documented
    r"^ssao_ref\.methods\.hbao_fields\.with_fields$",
    # PR01: Parameters {'exclude', 'methods', 'module', 'doc', 'check', 'name', 'own'} not documented
    r"^ssao_ref\.methods\.hbao_fields\.with_hbao_fields$",
    # PR01: Parameters {'seed', 'steps', 'power', 'radius', 'jitter', 'layer', 'max_radius_px', 'directions', 'ndotv_bias'} not documented
    r"^ssao_ref\.methods\.hbao_plus\.HBAOPlusParams$",
    # PR01: Parameters {'gbuffer', 'params'} not documented
    r"^ssao_ref\.methods\.hbao_plus\.check_hbao_plus_params$",
    # PR01: Parameters {'path', 'flip_y', 'key'} not documented
    r"^ssao_ref\.oracle\.buffers\.read_ao$",
    # RT03: Return value has no description
    r"^ssao_ref\.oracle\.buffers\.read_camera$",
    # PR01: Parameters {'path', 'flip_y', 'key'} not documented
    r"^ssao_ref\.oracle\.buffers\.read_depth$",
    # PR01: Parameters {'path', 'flip_y', 'key'} not documented
    r"^ssao_ref\.oracle\.buffers\.read_normals$",
    # PR01: Parameters {'path', 'data'} not documented
    r"^ssao_ref\.oracle\.buffers\.write_atomic$",
    # PR01: Parameters {'half'} not documented
    r"^ssao_ref\.oracle\.buffers\.write_exr$",
    # PR07: Parameter "path" has no description
    r"^ssao_ref\.oracle\.buffers\.write_image$",
    # PR01: Parameters {'hbao', 'hbao_fast', 'gtao_fast', 'hbao_plus_fast', 'dual_resolution', 'dual_resolution_fast', 'x', 'hbao_plus', 'reference', 'reference_fast', 'multilayer', 'gtao', 'y', 'blur_fast', 'blur', 'multilayer_fast', 'params'} not documented
    r"^ssao_ref\.oracle\.explain\.Explanation$",
    # PR01: Parameters {'estimate', 'rays', 'stderr', 'bent_normal_eye'} not documented
    r"^ssao_ref\.oracle\.explain\.ReferenceExplanation$",
    # PR01: Parameters {'reference_zero', 'mean_deg', 'rms_deg', 'p95_deg', 'pixels', 'angle_deg', 'max_deg', 'beyond_3se', 'candidate_zero', 'median_deg', 'bands'} not documented
    r"^ssao_ref\.oracle\.metrics\.BentComparison$",
    # PR01: Parameters {'max_deg', 'beyond_3se', 'median_deg', 'mean_deg', 'rms_deg', 'p95_deg', 'pixels'} not documented
    r"^ssao_ref\.oracle\.metrics\.BentFigures$",
    # PR01: Parameters {'bias', 'orientation', 'max_abs', 'pixels', 'out_of_range_fraction', 'beyond_3se', 'flip_rmse_ratio', 'out_of_range', 'psnr', 'candidate_is', 'mae', 'above_1', 'below_0', 'rmse', 'bands', 'p95_abs'} not documented
    r"^ssao_ref\.oracle\.metrics\.Comparison$",
    # PR01: Parameters {'max_abs', 'psnr', 'pixels', 'rmse', 'beyond_3se', 'bias', 'p95_abs', 'mae'} not documented
    r"^ssao_ref\.oracle\.metrics\.Figures$",
    # PR01: Parameters {'value', 'name'} not documented
    r"^ssao_ref\.oracle\.metrics\.as_image$",
    # PR01: Parameters {'cand', 'covered'} not documented
    r"^ssao_ref\.oracle\.metrics\.check_candidate_finite$",
    # PR01: Parameters {'v'} not documented
    r"^ssao_ref\.oracle\.metrics\.json_number$",
    # PR01: Parameters {'stacklevel', 'ref', 'what', 'covered', 'occ'} not documented
    r"^ssao_ref\.oracle\.metrics\.orientation_check$",
    # PR01: Parameters {'index'} not documented
    r"^ssao_ref\.oracle\.metrics\.pixel_text$",
    # PR01: Parameters {'cand', 'stacklevel', 'candidate_is', 'covered'} not documented
    r"^ssao_ref\.oracle\.metrics\.range_slips$",
    # PR01: Parameters {'depth'} not documented
    r"^ssao_ref\.oracle\.output\.depth_preview$",
    # PR01: Parameters {'error', 'covered'} not documented
    r"^ssao_ref\.oracle\.output\.error_heatmap$",
    # PR01: Parameters {'arrays'} not documented
    r"^ssao_ref\.oracle\.output\.exr_channels$",
    # PR01: Parameters {'mismatch', 'depth'} not documented
    r"^ssao_ref\.oracle\.output\.mismatch_preview$",
    # PR01: Parameters {'normal'} not documented
    r"^ssao_ref\.oracle\.output\.normal_preview$",
    # PR01: Parameters {'comparison', 'out_dir', 'candidate_occlusion', 'covered', 'extra', 'reference_occlusion'} not documented
    r"^ssao_ref\.oracle\.output\.save_comparison$",
    # PR01: Parameters {'out_dir', 'extra_report', 'exr', 'result'} not documented
    r"^ssao_ref\.oracle\.output\.save_result$",
    # PR01: Parameters {'candidate_occlusion', 'covered', 'reference_occlusion'} not documented
    r"^ssao_ref\.oracle\.output\.side_by_side$",
    # PR01: Parameters {'occlusion', 'covered'} not documented
    r"^ssao_ref\.oracle\.output\.visibility_preview$",
    # PR01: Parameters {'seed_fraction_spread', 'seed_fraction', 'beyond_fraction', 'spread_rms', 'bias_tested', 'pixels', 'rmse', 'beyond_ok', 'bias_limit', 'beyond', 'allowed_fraction', 'bias_error', 'bias_ok', 'bias', 'consistent'} not documented
    r"^ssao_ref\.oracle\.verdict\.BandVerdict$",
    # PR01: Parameters {'rmse_change', 'steps', 'occlusion', 'error', 'tolerance', 'history', 'directions', 'method', 'params', 'converged'} not documented
    r"^ssao_ref\.oracle\.verdict\.HBAOLimit$",
    # PR01: Parameters {'method', 'samples', 'seeds', 'mean', 'gbuffer', 'spread', 'params'} not documented
    r"^ssao_ref\.oracle\.verdict\.HBAOSpread$",
    # PR01: Parameters {'counts', 'title', 'kernel', 'name', 'params'} not documented
    r"^ssao_ref\.oracle\.verdict\.Method$",
    # PR01: Parameters {'values', 'where'} not documented
    r"^ssao_ref\.oracle\.verdict\.Method\.make_params$",
    # PR01: Parameters {'rmse_change', 'steps', 'occlusion', 'error', 'tolerance', 'history', 'directions', 'method', 'params', 'converged'} not documented
    r"^ssao_ref\.oracle\.verdict\.MethodLimit$",
    # PR01: Parameters {'method', 'samples', 'seeds', 'mean', 'gbuffer', 'spread', 'params'} not documented
    r"^ssao_ref\.oracle\.verdict\.MethodSpread$",
    # PR01: Parameters {'mask'} not documented
    r"^ssao_ref\.oracle\.verdict\.MethodSpread\.seed_means$",
    # PR01: Parameters {'orientation', 'quantisation_step', 'out_of_range_fraction', 'flip_rmse_ratio', 'seeds', 'out_of_range', 'beyond_mask', 'test_level', 'candidate_is', 'bias_critical', 'false_alarm', 'overall', 'fraction_critical', 'above_1', 'pixel_probability', 'below_0', 'allowance', 'method', 'bands', 'params', 'consistent'} not documented
    r"^ssao_ref\.oracle\.verdict\.Verdict$",
    # PR01: Parameters {'name'} not documented
    r"^ssao_ref\.oracle\.verdict\.method$",
    # PR01: Parameters {'params'} not documented
    r"^ssao_ref\.oracle\.verdict\.method_of_params$",
    # PR01: Parameters {'data', 'base_dir', 'where'} not documented
    r"^ssao_ref\.parse_scene$",
    # PR01: Parameters {'vector', 'name', 'get', 'frame'} not documented
    r"^ssao_ref\.pipeline\.graph\.Output$",
    # PR01: Parameters {'effects'} not documented
    r"^ssao_ref\.pipeline\.graph\.Pipeline\.plan$",
    # PR01: Parameters {'*stages'} not documented
    r"^ssao_ref\.pipeline\.graph\.Pipeline\.with_stages$",
    # PR01: Parameters {'values', 'report', 'arrays'} not documented
    r"^ssao_ref\.pipeline\.graph\.Result$",
    # PR01: Parameters {'combine', 'doc', 'name', 'sees_all', 'outputs', 'run', 'needs', 'params'} not documented
    r"^ssao_ref\.pipeline\.graph\.Stage$",
    # PR01: Parameters {'scene', 'params', 'inputs', 'progress'} not documented
    r"^ssao_ref\.pipeline\.graph\.StageContext$",
    # PR01: Parameters {'outputs', 'seconds', 'name', 'params', 'details'} not documented
    r"^ssao_ref\.pipeline\.graph\.StageRun$",
    # PR01: Parameters {'mapping', 'where'} not documented
    r"^ssao_ref\.pipeline\.graph\.make_params$",
    # PR01: Parameters {'scene_effects', 'effects', 'pipeline'} not documented
    r"^ssao_ref\.pipeline\.graph\.normalize_effects$",
    # GL08: The object does not have a docstring
    r"^ssao_ref\.pipeline\.graph\.params_dict$",
    # PR01: Parameters {'bent_normals', 'comparisons'} not documented
    r"^ssao_ref\.pipeline\.stages\.CompareOut$",
    # PR01: Parameters {'gbuffer', 'eye_mesh'} not documented
    r"^ssao_ref\.pipeline\.stages\.GBufferOut$",
    # PR01: Parameters {'slices', 'radius_multiplier', 'step_noise', 'layer', 'jitter', 'max_radius_px', 'normal_length_lerp', 'slice_angles', 'sample_distribution_power', 'variant', 'centre_depth_scale', 'seed', 'steps', 'snap_samples', 'radius', 'final_value_power', 'tolerance', 'min_skip_px', 'small_radius_fade', 'falloff_range', 'max_count'} not documented
    r"^ssao_ref\.pipeline\.stages\.GTAOLimitParams$",
    # PR01: Parameters {'occlusion', 'bent_normal', 'layer'} not documented
    r"^ssao_ref\.pipeline\.stages\.GTAOOut$",
    # PR01: Parameters {'slices', 'radius_multiplier', 'step_noise', 'layer', 'jitter', 'seeds', 'max_radius_px', 'normal_length_lerp', 'slice_angles', 'sample_distribution_power', 'variant', 'centre_depth_scale', 'seed', 'steps', 'snap_samples', 'radius', 'final_value_power', 'min_skip_px', 'small_radius_fade', 'falloff_range'} not documented
    r"^ssao_ref\.pipeline\.stages\.GTAOSpreadParams$",
    # PR01: Parameters {'seed', 'steps', 'layer', 'radius', 'jitter', 'sample_layers', 'tolerance', 'sampling', 'angle_bias_deg', 'attenuation', 'max_radius_px', 'directions', 'max_count'} not documented
    r"^ssao_ref\.pipeline\.stages\.HBAOLimitParams$",
    # PR01: Parameters {'seed', 'steps', 'power', 'radius', 'jitter', 'layer', 'tolerance', 'max_radius_px', 'directions', 'max_count', 'ndotv_bias'} not documented
    r"^ssao_ref\.pipeline\.stages\.HBAOPlusLimitParams$",
    # PR01: Parameters {'seed', 'steps', 'power', 'radius', 'jitter', 'layer', 'seeds', 'max_radius_px', 'directions', 'ndotv_bias'} not documented
    r"^ssao_ref\.pipeline\.stages\.HBAOPlusSpreadParams$",
    # PR01: Parameters {'seed', 'steps', 'layer', 'radius', 'jitter', 'sample_layers', 'sampling', 'directions', 'seeds', 'attenuation', 'max_radius_px', 'angle_bias_deg'} not documented
    r"^ssao_ref\.pipeline\.stages\.HBAOSpreadParams$",
    # PR01: Parameters {'limit', 'layer'} not documented
    r"^ssao_ref\.pipeline\.stages\.LimitOut$",
    # PR01: Parameters {'seed', 'steps', 'radius', 'jitter', 'sampling', 'angle_bias_deg', 'blur', 'attenuation', 'max_radius_px', 'directions', 'guard_band', 'layers'} not documented
    r"^ssao_ref\.pipeline\.stages\.MultilayerParams$",
    # PR01: Parameters {'occlusion', 'layer'} not documented
    r"^ssao_ref\.pipeline\.stages\.OcclusionOut$",
    # PR01: Parameters {'reference', 'layer'} not documented
    r"^ssao_ref\.pipeline\.stages\.ReferenceOut$",
    # PR01: Parameters {'spread'} not documented
    r"^ssao_ref\.pipeline\.stages\.SpreadOut$",
    # PR01: Parameters {'scene', 'effects', 'progress'} not documented
    r"^ssao_ref\.pipeline\.stages\.render$",
    # PR01: Parameters {'kind', 'empty', 'camera', 'depth'} not documented
    r"^ssao_ref\.raster\.depth\.linear_depth$",
    # PR01: Parameters {'normal', 'position', 'depth', 'depth_error', 'camera', 'face'} not documented
    r"^ssao_ref\.raster\.gbuffer\.GBuffer$",
    # PR01: Parameters {'prefix'} not documented
    r"^ssao_ref\.raster\.gbuffer\.GBuffer\.arrays$",
    # PR01: Parameters {'k'} not documented
    r"^ssao_ref\.raster\.gbuffer\.GBuffer\.layer$",
    # PR01: Parameters {'_facing32', '_shares', 'n_faces', 'eye_from_world', '_vertices_eye', 'n_degenerate'} not documented
    r"^ssao_ref\.raster\.rasterizer\.EyeSpaceMesh$",
    # PR01: Parameters {'guard_band', 'layers'} not documented
    r"^ssao_ref\.raster\.rasterizer\.GBufferParams$",
    # RT03: Return value has no description
    r"^ssao_ref\.raster\.rasterizer\.eye_space_mesh$",
    # PR01: Parameters {'path', 'flip_y', 'key'} not documented
    r"^ssao_ref\.read_ao$",
    # RT03: Return value has no description
    r"^ssao_ref\.read_camera$",
    # PR01: Parameters {'path', 'flip_y', 'key'} not documented
    r"^ssao_ref\.read_depth$",
    # PR01: Parameters {'path', 'flip_y', 'key'} not documented
    r"^ssao_ref\.read_normals$",
    # PR01: Parameters {'task_rays', 'block_points'} not documented
    r"^ssao_ref\.reference\.estimator\.RayTuning$",
    # PR01: Parameters {'bent_normal_stderr_deg', 'bent_normal', 'samples', 'stderr', 'mismatch', 'occlusion', 'depth_offset'} not documented
    r"^ssao_ref\.reference\.estimator\.ReferenceAO$",
    # PR01: Parameters {'samples', 'seed', 'falloff', 'layer', 'radius', 'weighting', 'target', 'bent_normal', 'target_stderr'} not documented
    r"^ssao_ref\.reference\.estimator\.ReferenceParams$",
    # PR01: Parameters {'tasks', 'pixels', 'setup'} not documented
    r"^ssao_ref\.reference\.estimator\.ReferenceRays$",
    # PR01: Parameters {'bound'} not documented
    r"^ssao_ref\.reference\.origins\.max_offset$",
    # RT03: Return value has no description
    r"^ssao_ref\.reference\.origins\.offset_origins$",
    # PR07: Parameter "faces" has no description; PR07: Parameter "vertices" has no description
    r"^ssao_ref\.reference\.origins\.vertex_free_directions$",
    # PR01: Parameters {'n'} not documented; RT03: Return value has no description
    r"^ssao_ref\.reference\.qmc\.base_points$",
    # PR01: Parameters {'x'} not documented
    r"^ssao_ref\.reference\.qmc\.mix64$",
    # PR01: Parameters {'seed', 'replicates', 'falloff', 'ids', 'scene', 'radius', 'weighting', 'origin', 'bent_normal', 'frame'} not documented
    r"^ssao_ref\.reference\.rays\.RaySetup$",
    # PR01: Parameters {'task_rays', 'block_points'} not documented
    r"^ssao_ref\.reference\.rays\.RayTuning$",
    # PR01: Parameters {'shape', 'name', 'dtype'} not documented
    r"^ssao_ref\.reference\.rays\.Workspace\.get$",
    # PR01: Parameters {'fn', 'n', 'tuning'} not documented
    r"^ssao_ref\.reference\.rays\.by_blocks$",
    # PR07: Parameter "scene" has no description; PR07: Parameter "tuning" has no description; RT03: Return value has no description
    r"^ssao_ref\.reference\.rays\.make_setup$",
    # PR01: Parameters {'x', 'rot'} not documented
    r"^ssao_ref\.reference\.rays\.rotate$",
    # PR01: Parameters {'x'} not documented
    r"^ssao_ref\.reference\.rays\.row_absmax$",
    # PR01: Parameters {'x'} not documented
    r"^ssao_ref\.reference\.rays\.row_norms$",
    # PR07: Parameter "s" has no description
    r"^ssao_ref\.reference\.rays\.task_rays$",
    # PR07: Parameter "replicates" has no description; PR07: Parameter "tuning" has no description
    r"^ssao_ref\.reference\.rays\.tasks$",
    # PR07: Parameter "k0" has no description; PR07: Parameter "k1" has no description; PR07: Parameter "s" has no description; PR07: Parameter "tuning" has no description
    r"^ssao_ref\.reference\.rays\.trace_sums$",
    # PR07: Parameter "s" has no description
    r"^ssao_ref\.reference\.rays\.trace_task$",
    # PR01: Parameters {'t', 'face'} not documented
    r"^ssao_ref\.reference\.raytrace\.Hits$",
    # PR01: Parameters {'shift', 'embree', 'extent'} not documented
    r"^ssao_ref\.reference\.raytrace\.TraceScene$",
    # RT03: Return value has no description
    r"^ssao_ref\.reference\.raytrace\.build_scene$",
    # PR07: Parameter "scene" has no description
    r"^ssao_ref\.reference\.raytrace\.first_hits$",
    # PR01: Parameters {'fn', 'tasks', 'window'} not documented
    r"^ssao_ref\.reference\.raytrace\.map_ordered$",
    # PR01: Parameters {'points', 'offset', 'tolerance', 'pixels', 'face', 'shape', 'normals', 'matched'} not documented
    r"^ssao_ref\.reference\.surface\.MeshSurface$",
    # PR01: Parameters {'values', 'fill'} not documented
    r"^ssao_ref\.reference\.surface\.MeshSurface\.image$",
    # PR01: Parameters {'scene', 'effects', 'progress'} not documented
    r"^ssao_ref\.render$",
    # PR01: Parameters {'factor'} not documented
    r"^ssao_ref\.scene\.camera\.Camera\.downsampled$",
    # PR01: Parameters {'writeable', 'dtype'} not documented
    r"^ssao_ref\.scene\.camera\.Camera\.pixel_directions_eye$",
    # PR01: Parameters {'position_eye'} not documented
    r"^ssao_ref\.scene\.camera\.Camera\.project_eye$",
    # PR01: Parameters {'height', 'width'} not documented
    r"^ssao_ref\.scene\.camera\.Camera\.resized$",
    # PR01: Parameters {'depth'} not documented
    r"^ssao_ref\.scene\.camera\.Camera\.unproject$",
    # PR01: Parameters {'b'} not documented
    r"^ssao_ref\.scene\.camera\.Camera\.with_guard_band$",
    # PR01: Parameters {'extents'} not documented
    r"^ssao_ref\.scene\.meshes\.box$",
    # PR01: Parameters {'radius', 'height'} not documented
    r"^ssao_ref\.scene\.meshes\.capsule$",
    # PR01: Parameters {'parts'} not documented
    r"^ssao_ref\.scene\.meshes\.concatenate$",
    # PR01: Parameters {'radius', 'sections', 'height'} not documented
    r"^ssao_ref\.scene\.meshes\.cylinder$",
    # RT03: Return value has no description
    r"^ssao_ref\.scene\.meshes\.mesh_arrays$",
    # PR01: Parameters {'size'} not documented
    r"^ssao_ref\.scene\.meshes\.plane$",
    # PR01: Parameters {'radius', 'subdivisions'} not documented
    r"^ssao_ref\.scene\.meshes\.sphere$",
    # PR01: Parameters {'major_sections', 'minor_radius', 'major_radius', 'minor_sections'} not documented
    r"^ssao_ref\.scene\.meshes\.torus$",
    # PR01: Parameters {'mesh', 'description', 'effects', 'name', 'camera'} not documented
    r"^ssao_ref\.scene\.scenes\.Scene$",
    # PR01: Parameters {'height', 'width'} not documented
    r"^ssao_ref\.scene\.scenes\.Scene\.with_size$",
    # PR01: Parameters {'name'} not documented
    r"^ssao_ref\.scene\.scenes\.builtin_scene$",
    # PR01: Parameters {'path'} not documented
    r"^ssao_ref\.scene\.scenes\.load_scene$",
    # PR01: Parameters {'data', 'base_dir', 'where'} not documented
    r"^ssao_ref\.scene\.scenes\.parse_scene$",
    # PR01: Parameters {'border', 'A', 'x', 'sigma_spatial', 'offsets', 'sigma_range', 'y'} not documented
    r"^ssao_ref\.spec\.bilateral\.bilateral_pixel$",
    # RT03: Return value has no description
    r"^ssao_ref\.spec\.bilateral\.bilateral_spec$",
    # PR01: Parameters {'border', 'n', 'i'} not documented
    r"^ssao_ref\.spec\.bilateral\.border_index$",
    # PR01: Parameters {'rule', 'sigma_spatial', 'Z', 'y', 'A', 'offsets', 'x', 'border'} not documented
    r"^ssao_ref\.spec\.bilateral\.cross_bilateral_pixel$",
    # PR01: Parameters {'sigma_range', 'depth_threshold'} not documented; RT03: Return value has no description
    r"^ssao_ref\.spec\.bilateral\.cross_bilateral_spec$",
    # PR01: Parameters {'z_q', 'z_p'} not documented
    r"^ssao_ref\.spec\.bilateral\.empty_pixels_give_no_weight$",
    # PR01: Parameters {'dy', 'sigma_spatial', 'dx'} not documented
    r"^ssao_ref\.spec\.bilateral\.g_d$",
    # PR01: Parameters {'sigma_range', 'a_p', 'a_q'} not documented
    r"^ssao_ref\.spec\.bilateral\.g_r$",
    # PR01: Parameters {'sigma_range', 'relative', 'z_q', 'z_p'} not documented
    r"^ssao_ref\.spec\.bilateral\.gaussian_depth_range$",
    # PR01: Parameters {'rule', 'sigma_spatial', 'scale', 'radius', 'y', 'x', 'border', 'I_high', 'I_low', 'S'} not documented
    r"^ssao_ref\.spec\.bilateral\.joint_bilateral_upsample_pixel$",
    # RT03: Return value has no description
    r"^ssao_ref\.spec\.bilateral\.joint_bilateral_upsample_spec$",
    # PR01: Parameters {'n_low', 'n_high', 'scale', 'i'} not documented
    r"^ssao_ref\.spec\.bilateral\.low_resolution_position$",
    # PR01: Parameters {'u', 'n_low'} not documented
    r"^ssao_ref\.spec\.bilateral\.nearest_low_resolution_index$",
    # PR01: Parameters {'total', 'fallback', 'k'} not documented
    r"^ssao_ref\.spec\.bilateral\.normalise$",
    # PR01: Parameters {'radius', 'filter_pass', 'image'} not documented
    r"^ssao_ref\.spec\.bilateral\.separable_approximation$",
    # PR01: Parameters {'relative', 'z_q', 'depth_threshold', 'z_p'} not documented
    r"^ssao_ref\.spec\.bilateral\.step_range$",
    # PR01: Parameters {'radius', 'window'} not documented
    r"^ssao_ref\.spec\.bilateral\.window_offsets$",
    # PR01: Parameters {'spread', 'threshold'} not documented
    r"^ssao_ref\.spec\.dual_resolution\.above_threshold$",
    # PR01: Parameters {'n_half', 'n_full', 'i'} not documented
    r"^ssao_ref\.spec\.dual_resolution\.containing_half_pixel$",
    # PR01: Parameters {'mesh', 'threshold', 'kernel', 'layers', 'guard_band', '**hbao_params', 'camera'} not documented
    r"^ssao_ref\.spec\.dual_resolution\.dual_resolution_spec$",
    # RT03: Return value has no description
    r"^ssao_ref\.spec\.dual_resolution\.recompute_mask_spec$",
    # PR07: Parameter "half_occlusion" has no description; RT03: Return value has no description
    r"^ssao_ref\.spec\.dual_resolution\.spread_spec$",
    # PR01: Parameters {'value', 'R_px', 'slices', 'jitter', 'z_P', 'fade', 'bent_normal', 'N_plane', 'V', 'x', 'N', 'visibility', 'R_eff', 'y', 'rotation_rad', 'P', 'skipped', 'dir_P', 'params', 'visibility_mean'} not documented
    r"^ssao_ref\.spec\.gtao\.GTAOPixelTrace$",
    # PR01: Parameters {'r', 'pixel', 'j', 't_px', 'cos_h', 'ignored', 'point_px', 'horizon_cos', 'depth', 'side', 'depth_read', 'weight', 'cos_used', 'S'} not documented
    r"^ssao_ref\.spec\.gtao\.GTAOSampleTrace$",
    # PR01: Parameters {'d', 'samples', 't', 'visibility', 'n_rad', 'bent', 'horizon_cos_init', 'horizon_cos', 'n_p_length', 'h1_rad', 'k', 'h0_rad', 'n_p_weight', 'phi_rad'} not documented
    r"^ssao_ref\.spec\.gtao\.SliceTrace$",
    # PR01: Parameters {'h1', 'h0', 'n'} not documented
    r"^ssao_ref\.spec\.gtao\.bent_integral$",
    # PR01: Parameters {'N', 'bent_sum'} not documented
    r"^ssao_ref\.spec\.gtao\.bent_normal$",
    # PR01: Parameters {'z_P', 'scale'} not documented
    r"^ssao_ref\.spec\.gtao\.centre_pull$",
    # PR01: Parameters {'h', 'n'} not documented
    r"^ssao_ref\.spec\.gtao\.clamp_horizon$",
    # PR01: Parameters {'visibility'} not documented
    r"^ssao_ref\.spec\.gtao\.clip_visibility$",
    # PR01: Parameters {'radius', 'radius_multiplier'} not documented
    r"^ssao_ref\.spec\.gtao\.effective_radius$",
    # PR01: Parameters {'cos_h', 'r', 'falloff_range', 'low'} not documented
    r"^ssao_ref\.spec\.gtao\.falloff_lerp$",
    # PR01: Parameters {'visibility', 'power'} not documented
    r"^ssao_ref\.spec\.gtao\.final_power$",
    # PR01: Parameters {'j', 'R_px', 'steps', 'power', 'noise', 'min_skip_px'} not documented
    r"^ssao_ref\.spec\.gtao\.gtao_sample_distance$",
    # PR01: Parameters {'gbuffer', '**params', 'pixels'} not documented
    r"^ssao_ref\.spec\.gtao\.gtao_spec$",
    # PR01: Parameters {'H', 'V'} not documented
    r"^ssao_ref\.spec\.gtao\.horizon_cosine$",
    # PR01: Parameters {'h', 'n'} not documented
    r"^ssao_ref\.spec\.gtao\.inner_integral$",
    # PR01: Parameters {'n'} not documented
    r"^ssao_ref\.spec\.gtao\.low_horizon_cosines$",
    # PR01: Parameters {'amount', 'n_p'} not documented
    r"^ssao_ref\.spec\.gtao\.normal_length_lerp$",
    # PR01: Parameters {'t', 'N', 'V'} not documented
    r"^ssao_ref\.spec\.gtao\.projected_normal$",
    # PR01: Parameters {'dir_P', 't'} not documented
    r"^ssao_ref\.spec\.gtao\.screen_direction$",
    # PR01: Parameters {'rotation_rad', 'slices'} not documented
    r"^ssao_ref\.spec\.gtao\.slice_angles$",
    # PR01: Parameters {'phi', 'V'} not documented
    r"^ssao_ref\.spec\.gtao\.slice_direction_screen$",
    # PR01: Parameters {'phi', 'V'} not documented
    r"^ssao_ref\.spec\.gtao\.slice_direction_view$",
    # PR01: Parameters {'R_px'} not documented
    r"^ssao_ref\.spec\.gtao\.small_radius_fade$",
    # PR01: Parameters {'camera', 'q', 'z_read'} not documented
    r"^ssao_ref\.spec\.gtao\.snapped_sample$",
    # PR01: Parameters {'jitter', 'j', 'k', 'steps'} not documented
    r"^ssao_ref\.spec\.gtao\.step_noise_r1$",
    # PR01: Parameters {'dir_P'} not documented
    r"^ssao_ref\.spec\.gtao\.view_vector$",
    # PR01: Parameters {'d', 'samples', 'T', 'sin_theta_T', 'WAO', 'D', 'i', 'phi_rad', 'sin_theta_T_bias'} not documented
    r"^ssao_ref\.spec\.hbao\.DirectionTrace$",
    # PR01: Parameters {'value', 'R_px', 'jitter', 'z_P', 'N_plane', 'x', 'mean_WAO', 'step_px', 'N', 'y', 'rotation_rad', 'P', 'skipped', 'dir_P', 'directions', 'params'} not documented
    r"^ssao_ref\.spec\.hbao\.PixelTrace$",
    # PR01: Parameters {'pixel', 'W', 'WAO', 'H', 'point_px', 'horizon_rose', 'depth', 'depth_read', 'S', 'AO', 'r', 'rise', 'AO_prev', 't_px', 'WAO_added', 'sin_theta_H', 'k', 'ignored', 'sin_theta_T_bias'} not documented
    r"^ssao_ref\.spec\.hbao\.SampleTrace$",
    # PR01: Parameters {'r'} not documented
    r"^ssao_ref\.spec\.hbao\.attenuation_weight$",
    # PR01: Parameters {'T', 'bias_rad'} not documented
    r"^ssao_ref\.spec\.hbao\.biased_tangent_sine$",
    # PR01: Parameters {'WAO_of_directions'} not documented
    r"^ssao_ref\.spec\.hbao\.clip_mean$",
    # PR01: Parameters {'rotation_rad', 'directions'} not documented
    r"^ssao_ref\.spec\.hbao\.direction_angles$",
    # PR01: Parameters {'dir_P', 'N'} not documented
    r"^ssao_ref\.spec\.hbao\.edge_on_clamp$",
    # PR01: Parameters {'x_px', 'y_px', 'camera'} not documented
    r"^ssao_ref\.spec\.hbao\.eye_ray$",
    # PR01: Parameters {'gbuffer', '**params', 'pixels'} not documented
    r"^ssao_ref\.spec\.hbao\.hbao_spec$",
    # PR01: Parameters {'AO', 'AO_prev'} not documented
    r"^ssao_ref\.spec\.hbao\.horizon_rises$",
    # PR01: Parameters {'x', 'offset', 'y', 'shape'} not documented
    r"^ssao_ref\.spec\.hbao\.nearest_pixel$",
    # PR01: Parameters {'seed', 'x', 'directions', 'jitter', 'y', 'camera'} not documented
    r"^ssao_ref\.spec\.hbao\.pixel_pattern$",
    # PR01: Parameters {'radius', 'focal_px', 'z_P', 'max_radius_px'} not documented
    r"^ssao_ref\.spec\.hbao\.projected_radius_px$",
    # PR01: Parameters {'k', 'jitter', 'step'} not documented
    r"^ssao_ref\.spec\.hbao\.sample_distance$",
    # PR01: Parameters {'r', 'z_S', 'pixel', 'z_read'} not documented
    r"^ssao_ref\.spec\.hbao\.sample_is_ignored$",
    # PR01: Parameters {'dir_pixel', 'N_plane', 'z_read', 'P', 'dir_point'} not documented
    r"^ssao_ref\.spec\.hbao\.subpixel_correction$",
    # PR01: Parameters {'dir_P', 'N', 'D'} not documented
    r"^ssao_ref\.spec\.hbao\.tangent_in_slice$",
    # PR01: Parameters {'d', 'samples', 'i', 'sum', 'phi_rad'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.DirectionTrace$",
    # PR01: Parameters {'value', 'R_px', 'scale', 'jitter', 'z_P', 'sum', 'x', 'AO', 'step_px', 'N', 'visibility', 'y', 'rotation_rad', 'visibility_pow', 'P', 'skipped', 'directions', 'params'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.PixelTrace$",
    # PR01: Parameters {'NdotV', 'V_length', 'texel', 't_px', 'falloff_clamped', 'offset_px', 'term', 'k', 'depth_read', 'ndotv_clamped', 'ignored', 'S'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.SampleTrace$",
    # PR01: Parameters {'bias'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.ao_multiplier$",
    # PR01: Parameters {'N', 'neg_inv_R2', 'bias', 'P', 'S'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.ao_term$",
    # PR01: Parameters {'t'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.circle_arcs$",
    # PR01: Parameters {'radius', 'focal_px', 'z_P', 'max_radius_px'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.disc_radius_px$",
    # PR01: Parameters {'hbao_jitter'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.first_jitter$",
    # PR01: Parameters {'x', 'normal', 'y'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.geometric_normal$",
    # PR07: Parameter "gbuffer" has no description; RT03: Return value has no description
    r"^ssao_ref\.spec\.hbao_plus\.hbao_plus_exact_limit$",
    # PR01: Parameters {'gbuffer', '**params', 'pixels'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.hbao_plus_spec$",
    # PR01: Parameters {'visibility', 'power'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.occlusion_from_visibility$",
    # PR01: Parameters {'k', 'jitter', 'step'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.ray_distance_px$",
    # PR01: Parameters {'texel', 'z_read'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.sample_is_ignored$",
    # PR01: Parameters {'camera', 'q', 'z_read'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.sample_point$",
    # PR01: Parameters {'x', 'offset', 'y', 'shape'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.snapped_texel$",
    # PR01: Parameters {'R_px', 'steps'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.step_size_px$",
    # PR01: Parameters {'qx', 'layer', 'radius', 'gbuffer', 'y', 'qy', 'x', 'ndotv_bias'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.texel_term$",
    # PR01: Parameters {'R_px'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.texel_weights$",
    # PR01: Parameters {'AO'} not documented
    r"^ssao_ref\.spec\.hbao_plus\.visibility_map$",
    # PR01: Parameters {'wao', 'best_layers', 'locations', 'sin_tangent', 'phi_rad'} not documented
    r"^ssao_ref\.spec\.multilayer\.DirectionTrace$",
    # PR01: Parameters {'t_px', 'samples', 'pixel', 'offset_px'} not documented
    r"^ssao_ref\.spec\.multilayer\.Location$",
    # PR01: Parameters {'x', 'directions', 'occlusion', 'r_px', 'y'} not documented
    r"^ssao_ref\.spec\.multilayer\.PixelTrace$",
    # PR01: Parameters {'r', 'depth', 'layer', 'depth_read', 'weight', 'ao'} not documented
    r"^ssao_ref\.spec\.multilayer\.Sample$",
    # PR01: Parameters {'locations'} not documented
    r"^ssao_ref\.spec\.multilayer\.best_choice$",
    # PR01: Parameters {'chosen'} not documented
    r"^ssao_ref\.spec\.multilayer\.choice_wao$",
    # PR01: Parameters {'waos'} not documented
    r"^ssao_ref\.spec\.multilayer\.clipped_mean$",
    # PR01: Parameters {'seed', 'steps', 'layer', 'sample_layers', 'gbuffer', 'y', 'radius', 'jitter', 'sampling', 'angle_bias_deg', 'attenuation', 'max_radius_px', 'directions', 'x'} not documented
    r"^ssao_ref\.spec\.multilayer\.multilayer_pixel$",
    # PR01: Parameters {'sample_layers', 'gbuffer', '**params'} not documented
    r"^ssao_ref\.spec\.multilayer\.multilayer_spec$",
    # PR01: Parameters {'replicate_means', 'phi', 'origin', 'normal', 'bent_normal', 'towards', 'bound', 'weight', 'u1', 'sobol_index', 'direction', 'point', 't', 't1', 't2', 'occluded', 'bent_vector', 'face', 'replicate_bent', 'bent_normal_stderr_deg', 'replicate'} not documented
    r"^ssao_ref\.spec\.reference\.RayTrace$",
    # PR01: Parameters {'camera', 'trace'} not documented
    r"^ssao_ref\.spec\.reference\.bent_normal_eye$",
    # PR01: Parameters {'replicate_bent'} not documented
    r"^ssao_ref\.spec\.reference\.bent_normal_from_replicates$",
    # PR01: Parameters {'vertices'} not documented
    r"^ssao_ref\.spec\.reference\.embree_frame$",
    # PR07: Parameter "faces" has no description; PR07: Parameter "ray_origins" has no description; PR07: Parameter "vertices" has no description
    r"^ssao_ref\.spec\.reference\.first_hits$",
    # PR01: Parameters {'t1', 'n', 't2', 'u1', 'weighting', 'phi'} not documented
    r"^ssao_ref\.spec\.reference\.hemisphere_direction$",
    # PR01: Parameters {'radius', 't', 'falloff'} not documented
    r"^ssao_ref\.spec\.reference\.hit_weight$",
    # PR01: Parameters {'point_error', 'shift', 'point', 'extent'} not documented
    r"^ssao_ref\.spec\.reference\.origin_bound$",
    # PR01: Parameters {'normal', 'point', 'towards', 'facing', 'c'} not documented
    r"^ssao_ref\.spec\.reference\.ray_origin$",
    # PR01: Parameters {'target_stderr', 'target'} not documented; PR07: Parameter "gbuffer" has no description
    r"^ssao_ref\.spec\.reference\.reference_pixel_spec$",
    # RT03: Return value has no description
    r"^ssao_ref\.spec\.reference\.reference_point_spec$",
    # PR01: Parameters {'weight', 'replicates', 'n'} not documented; RT03: Return value has no description
    r"^ssao_ref\.spec\.reference\.replicate_estimate$",
    # PR01: Parameters {'seed', 'replicates', 'n', 'index'} not documented; RT03: Return value has no description
    r"^ssao_ref\.spec\.reference\.shifted_points$",
    # PR01: Parameters {'n'} not documented
    r"^ssao_ref\.spec\.reference\.tangent_frame$",
    # PR01: Parameters {'direction', 'normal', 'weight', 'weighting'} not documented; RT03: Return value has no description
    r"^ssao_ref\.spec\.reference\.unoccluded_vector$",
    # RT03: Return value has no description
    r"^ssao_ref\.study\.figures\.convergence_figure$",
    # PR01: Parameters {'rows', 'sampling', 'attenuation'} not documented
    r"^ssao_ref\.study\.figures\.diagonal_rows$",
    # RT03: Return value has no description
    r"^ssao_ref\.study\.figures\.grid_heatmap_figure$",
    # RT03: Return value has no description
    r"^ssao_ref\.study\.figures\.pareto_figure$",
    # PR01: Parameters {'fig', 'stem', 'dpi', 'formats'} not documented
    r"^ssao_ref\.study\.figures\.save_figure$",
    # PR01: Parameters {'out', 'study'} not documented
    r"^ssao_ref\.study\.figures\.write_figures$",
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
    # PR01: Parameters {'vertices_rel', 'normal'} not documented
    r"^ssao_ref\.testing\.analytic\.polygon_form_factor$",
    # PR01: Parameters {'vertices_rel', 'normal', 'weighting'} not documented
    r"^ssao_ref\.testing\.analytic\.polygon_occlusion$",
    # PR01: Parameters {'vertices_rel'} not documented
    r"^ssao_ref\.testing\.analytic\.polygon_solid_angle$",
    # PR01: Parameters {'point', 'mesh', 'bent_normal_slope_deg', 'occlusion', 'occlusion_slope', 'name', 'bent_normal_bound_deg', 'normal', 'bent_normal', 'towards', 'occlusion_bound', 'camera'} not documented
    r"^ssao_ref\.testing\.closed_forms\.ClosedForm$",
    # PR01: Parameters {'shift'} not documented
    r"^ssao_ref\.testing\.closed_forms\.ClosedForm\.bent_normal_tolerance_deg$",
    # PR01: Parameters {'layers'} not documented
    r"^ssao_ref\.testing\.closed_forms\.ClosedForm\.gbuffer$",
    # PR01: Parameters {'shift'} not documented
    r"^ssao_ref\.testing\.closed_forms\.ClosedForm\.occlusion_tolerance$",
    # RT03: Return value has no description
    r"^ssao_ref\.testing\.closed_forms\.groove_visibility$",
    # RT03: Return value has no description
    r"^ssao_ref\.testing\.closed_forms\.sphere_occlusion$",
    # RT03: Return value has no description
    r"^ssao_ref\.testing\.closed_forms\.step_visibility$",
    # PR01: Parameters {'size'} not documented
    r"^ssao_ref\.testing\.contact\.corner_mesh$",
    # PR01: Parameters {'split', 'size'} not documented
    r"^ssao_ref\.testing\.contact\.crease_mesh$",
    # PR01: Parameters {'p2', 'p3', 'p1', 'p0'} not documented
    r"^ssao_ref\.testing\.contact\.quad$",
    # PR01: Parameters {'*meshes'} not documented
    r"^ssao_ref\.testing\.contact\.union$",
    # GL08: The object does not have a docstring
    r"^ssao_ref\.testing\.gl_example\.main$",
    # PR01: Parameters {'occlusion', 'normal', 'depth'} not documented
    r"^ssao_ref\.testing\.gl_hbao\.GLHBAO$",
    # PR07: Parameter "camera" has no description; PR07: Parameter "mesh" has no description; RT03: Return value has no description
    r"^ssao_ref\.testing\.gl_hbao\.gl_hbao$",
    # PR01: Parameters {'depth_bits', 'depth', 'kind'} not documented
    r"^ssao_ref\.testing\.gpu_depth\.GPUDepth$",
    # PR07: Parameter "camera" has no description; PR07: Parameter "mesh" has no description; RT03: Return value has no description
    r"^ssao_ref\.testing\.gpu_depth\.gpu_depth$",
    # PR01: Parameters {'snap_px', 'depth'} not documented
    r"^ssao_ref\.testing\.gpu_depth\.max_silhouette_flips$",
    # PR01: Parameters {'px', 'depth', 'rel'} not documented
    r"^ssao_ref\.testing\.gpu_depth\.silhouette_mask$",
    # PR01: Parameters {'depth', 'camera'} not documented
    r"^ssao_ref\.testing\.gpu_depth\.window_depth$",
    # PR01: Parameters {'why', 'name', 'build'} not documented
    r"^ssao_ref\.testing\.hard_cases\.HardCase$",
    # GL08: The object does not have a docstring
    r"^ssao_ref\.testing\.hard_cases\.by_name$",
    # PR07: Parameter "occlusion" has no description
    r"^ssao_ref\.testing\.invariants\.check_ao_range$",
    # PR01: Parameters {'radius', 'gbuffer', 'seed', 'kernel'} not documented
    r"^ssao_ref\.testing\.invariants\.check_deterministic$",
    # PR01: Parameters {'gbuffer', 'normal_tol'} not documented
    r"^ssao_ref\.testing\.invariants\.check_gbuffer$",
    # PR01: Parameters {'radius', 'gbuffer', 'kernel', 'atol'} not documented
    r"^ssao_ref\.testing\.invariants\.check_more_layers_more_occlusion$",
    # PR01: Parameters {'height', 'width'} not documented; PR07: Parameter "kernel" has no description
    r"^ssao_ref\.testing\.invariants\.check_plane_unoccluded$",
    # PR01: Parameters {'scale', 'kernel', 'atol', 'radius', 'gbuffer'} not documented
    r"^ssao_ref\.testing\.invariants\.check_scale_invariance$",
    # PR01: Parameters {'fov_y_deg', 'tilt_deg', 'distance', 'height', 'width'} not documented
    r"^ssao_ref\.testing\.invariants\.plane_gbuffer$",
    # PR01: Parameters {'gbuffer', 'scale'} not documented
    r"^ssao_ref\.testing\.invariants\.scaled_gbuffer$",
    # PR01: Parameters {'fov_y_deg', 'distance', 'height', 'width', 'target'} not documented
    r"^ssao_ref\.testing\.strategies\.cameras$",
    # PR01: Parameters {'height', 'width', 'empty_fraction'} not documented
    r"^ssao_ref\.testing\.strategies\.depth_images$",
    # PR01: Parameters {'hi', 'height', 'width', 'lo', 'dtype'} not documented
    r"^ssao_ref\.testing\.strategies\.images$",
    # PR01: Parameters {'points', 'tilt_deg', 'camera'} not documented
    r"^ssao_ref\.testing\.strategies\.planar_triangulations$",
    # PR01: Parameters {'seed', 'count', 'extent'} not documented
    r"^ssao_ref\.testing\.strategies\.triangle_soups$",
    # PR01: Parameters {'z_min'} not documented
    r"^ssao_ref\.testing\.strategies\.unit_vectors$",
    # PR01: Parameters {'half'} not documented
    r"^ssao_ref\.write_exr$",
    # PR07: Parameter "path" has no description
    r"^ssao_ref\.write_image$",
}

#: Warnings the build drops: ``(location regex, message regex, the fix)``. The location is
#: the ``path:line`` Sphinx prints (for a docstring, ``docstring of dotted.name``).
KNOWN_WARNINGS: list[tuple[str, str, str]] = [
    ('docstring\\ of\\ ssao_ref\\.methods\\.hbao\\.rotation_tile:',
     'Unknown\\ target\\ name:\\ "1"\\.',
     'ssao_ref.methods.hbao.rotation_tile: cites [1]_ without a matching References entry in the same docstring: add it (numpydoc resolves citations per docstring)'),
    ('docstring\\ of\\ ssao_ref\\.raster\\.rasterizer\\.rasterize:',
     'Undefined\\ substitution\\ referenced:\\ "a\\ x"\\.',
     'ssao_ref.raster.rasterizer.rasterize: |a x| is read as a reST substitution: put the formula in a literal (``...``) or :math:'),
    ('docstring\\ of\\ ssao_ref\\.raster\\.rasterizer\\.rasterize:',
     'Undefined\\ substitution\\ referenced:\\ "b\\ y"\\.',
     'ssao_ref.raster.rasterizer.rasterize: |b y| is read as a reST substitution: put the formula in a literal (``...``) or :math:'),
    ('docstring\\ of\\ ssao_ref\\.raster\\.rasterizer\\.rasterize:',
     'Undefined\\ substitution\\ referenced:\\ "c"\\.',
     'ssao_ref.raster.rasterizer.rasterize: |c| is read as a reST substitution: put the formula in a literal (``...``) or :math:'),
    ('docstring\\ of\\ ssao_ref\\.reference\\.qmc\\.mix64:',
     'Unknown\\ target\\ name:\\ "2"\\.',
     'ssao_ref.reference.qmc.mix64: cites [2]_ without a matching References entry in the same docstring: add it (numpydoc resolves citations per docstring)'),
    ('docstring\\ of\\ ssao_ref\\.reference\\.qmc\\.tangent_frames:',
     'Unknown\\ target\\ name:\\ "3"\\.',
     'ssao_ref.reference.qmc.tangent_frames: cites [3]_ without a matching References entry in the same docstring: add it (numpydoc resolves citations per docstring)'),
    ('docstring\\ of\\ ssao_ref\\.reference\\.surface\\.SNAP_PX:',
     'Undefined\\ substitution\\ referenced:\\ "dz/dx"\\.',
     'ssao_ref.reference.surface.SNAP_PX: |dz/dx| is read as a reST substitution: put the formula in a literal (``...``) or :math:'),
    ('docstring\\ of\\ ssao_ref\\.reference\\.surface\\.SNAP_PX:',
     'Undefined\\ substitution\\ referenced:\\ "dz/dy"\\.',
     'ssao_ref.reference.surface.SNAP_PX: |dz/dy| is read as a reST substitution: put the formula in a literal (``...``) or :math:'),
    ('docstring\\ of\\ ssao_ref\\.methods\\.hbao:',
     'Unknown\\ target\\ name:\\ "1"\\.',
     'ssao_ref.methods.hbao: cites [1]_ without a matching References entry in the same docstring: add it (numpydoc resolves citations per docstring)'),
    ('api/ssao_ref\\.oracle\\.metrics\\.rst:\\d+:<autosummary>',
     'Inline\\ literal\\ start\\-string\\ without\\ end\\-string\\.',
     "ssao_ref.oracle.metrics (autosummary summary lines): a summary line whose first sentence ends inside a ``literal`` (autosummary cuts it at the first '. '): reword the summary line"),
    ('docstring\\ of\\ ssao_ref\\.reference\\.estimator:',
     'Unknown\\ target\\ name:\\ "3"\\.',
     'ssao_ref.reference.estimator: cites [3]_ without a matching References entry in the same docstring: add it (numpydoc resolves citations per docstring)'),
    ('docstring\\ of\\ ssao_ref\\.reference\\.estimator:',
     'Unknown\\ target\\ name:\\ "1"\\.',
     'ssao_ref.reference.estimator: cites [1]_ without a matching References entry in the same docstring: add it (numpydoc resolves citations per docstring)'),
    ('docstring\\ of\\ ssao_ref\\.reference\\.estimator:',
     'Unknown\\ target\\ name:\\ "4"\\.',
     'ssao_ref.reference.estimator: cites [4]_ without a matching References entry in the same docstring: add it (numpydoc resolves citations per docstring)'),
    ('api/ssao_ref\\.reference\\.origins\\.rst:\\d+:<autosummary>',
     'Inline\\ literal\\ start\\-string\\ without\\ end\\-string\\.',
     "ssao_ref.reference.origins (autosummary summary lines): a summary line whose first sentence ends inside a ``literal`` (autosummary cuts it at the first '. '): reword the summary line"),
    ('api/ssao_ref\\.reference\\.qmc\\.rst:\\d+:<autosummary>',
     'Unknown\\ target\\ name:\\ "3"\\.',
     'ssao_ref.reference.qmc (autosummary summary lines): cites [3]_ without a matching References entry in the same docstring: add it (numpydoc resolves citations per docstring)'),
    ('api/ssao_ref\\.reference\\.qmc\\.rst:\\d+:<autosummary>',
     'Unknown\\ target\\ name:\\ "2"\\.',
     'ssao_ref.reference.qmc (autosummary summary lines): cites [2]_ without a matching References entry in the same docstring: add it (numpydoc resolves citations per docstring)'),
    ('api/ssao_ref\\.spec\\.gtao\\.rst:\\d+:<autosummary>',
     'Inline\\ literal\\ start\\-string\\ without\\ end\\-string\\.',
     "ssao_ref.spec.gtao (autosummary summary lines): a summary line whose first sentence ends inside a ``literal`` (autosummary cuts it at the first '. '): reword the summary line"),
    ('api/ssao_ref\\.spec\\.hbao\\.rst:\\d+:<autosummary>',
     'Inline\\ literal\\ start\\-string\\ without\\ end\\-string\\.',
     "ssao_ref.spec.hbao (autosummary summary lines): a summary line whose first sentence ends inside a ``literal`` (autosummary cuts it at the first '. '): reword the summary line"),
    ('api/ssao_ref\\.spec\\.reference\\.rst:\\d+:<autosummary>',
     'Inline\\ literal\\ start\\-string\\ without\\ end\\-string\\.',
     "ssao_ref.spec.reference (autosummary summary lines): a summary line whose first sentence ends inside a ``literal`` (autosummary cuts it at the first '. '): reword the summary line"),
    ('api/ssao_ref\\.methods\\.gtao\\.rst:\\d+',
     'Citation \\[R[0-9a-f]+-\\d+\\] is not referenced\\.',
     "ssao_ref.methods.gtao: the module docstring's References entry is never cited: cite it with [1]_ where the text uses it"),
    ('api/ssao_ref\\.spec\\.multilayer\\.rst:\\d+',
     'Citation \\[R[0-9a-f]+-\\d+\\] is not referenced\\.',
     "ssao_ref.spec.multilayer: the module docstring's References entry is never cited: cite it with [1]_ where the text uses it"),
    ('api/ssao_ref\\.testing\\.analytic\\.rst:\\d+',
     'Citation \\[R[0-9a-f]+-\\d+\\] is not referenced\\.',
     "ssao_ref.testing.analytic: the module docstring's References entry is never cited: cite it with [1]_ where the text uses it"),
    ('api/ssao_ref\\.testing\\.closed_forms\\.rst:\\d+',
     'Citation \\[R[0-9a-f]+-\\d+\\] is not referenced\\.',
     "ssao_ref.testing.closed_forms: the module docstring's References entry is never cited: cite it with [1]_ where the text uses it"),
    ('docstring\\ of\\ ssao_ref\\.methods\\.bilateral\\.BlurParams\\.resolved_depth_threshold:',
     'py:data\\ reference\\ target\\ not\\ found:\\ DEFAULT_DEPTH_THRESHOLD',
     "ssao_ref.methods.bilateral.BlurParams.resolved_depth_threshold: refers to DEFAULT_DEPTH_THRESHOLD, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``DEFAULT_DEPTH_THRESHOLD``"),
    ('docstring\\ of\\ ssao_ref\\.methods\\.gtao\\.gtao:',
     'py:data\\ reference\\ target\\ not\\ found:\\ CHUNK',
     "ssao_ref.methods.gtao.gtao: refers to CHUNK, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``CHUNK``"),
    ('docstring\\ of\\ ssao_ref\\.methods\\.hbao\\.hbao:',
     'py:data\\ reference\\ target\\ not\\ found:\\ BLOCK',
     "ssao_ref.methods.hbao.hbao: refers to BLOCK, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``BLOCK``"),
    ('docstring\\ of\\ ssao_ref\\.methods\\.hbao\\.hbao:',
     'py:data\\ reference\\ target\\ not\\ found:\\ GATHERED_STEPS',
     "ssao_ref.methods.hbao.hbao: refers to GATHERED_STEPS, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``GATHERED_STEPS``"),
    ('docstring\\ of\\ ssao_ref\\.methods\\.hbao_plus\\.hbao_plus:',
     'py:data\\ reference\\ target\\ not\\ found:\\ CHUNK',
     "ssao_ref.methods.hbao_plus.hbao_plus: refers to CHUNK, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``CHUNK``"),
    ('docstring\\ of\\ ssao_ref\\.oracle\\.verdict\\.Method\\.make_params:',
     'py:attr\\ reference\\ target\\ not\\ found:\\ params',
     "ssao_ref.oracle.verdict.Method.make_params: refers to params, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``params``"),
    ('docstring\\ of\\ ssao_ref\\.oracle\\.verdict\\.method_limit:',
     'py:attr\\ reference\\ target\\ not\\ found:\\ Method\\.counts',
     "ssao_ref.oracle.verdict.method_limit: refers to Method.counts, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``Method.counts``"),
    ('docstring\\ of\\ ssao_ref\\.pipeline\\.stages\\.MultilayerParams:',
     'py:data\\ reference\\ target\\ not\\ found:\\ MULTILAYER_GUARD_BAND',
     "ssao_ref.pipeline.stages.MultilayerParams: refers to MULTILAYER_GUARD_BAND, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``MULTILAYER_GUARD_BAND``"),
    ('docstring\\ of\\ ssao_ref\\.pipeline\\.stages\\._multilayer_band:',
     'py:data\\ reference\\ target\\ not\\ found:\\ MULTILAYER_GUARD_BAND',
     "ssao_ref.pipeline.stages._multilayer_band: refers to MULTILAYER_GUARD_BAND, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``MULTILAYER_GUARD_BAND``"),
    ('docstring\\ of\\ ssao_ref\\.reference\\.rays\\.BENT_QUANTUM:',
     'py:data\\ reference\\ target\\ not\\ found:\\ _BENT_RUN',
     'ssao_ref.reference.rays.BENT_QUANTUM: refers to the private name _BENT_RUN, which has no API page: write it as ``_BENT_RUN`` (a literal), or make it public'),
    ('docstring\\ of\\ ssao_ref\\.reference\\.raytrace\\.cached_scene:',
     'py:data\\ reference\\ target\\ not\\ found:\\ _CACHE_SIZE',
     'ssao_ref.reference.raytrace.cached_scene: refers to the private name _CACHE_SIZE, which has no API page: write it as ``_CACHE_SIZE`` (a literal), or make it public'),
    ('docstring\\ of\\ ssao_ref\\.spec\\.bilateral\\.cross_bilateral_pixel:',
     'py:func\\ reference\\ target\\ not\\ found:\\ depth_range',
     "ssao_ref.spec.bilateral.cross_bilateral_pixel: refers to depth_range, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``depth_range``"),
    ('docstring\\ of\\ ssao_ref\\.spec\\.bilateral\\.joint_bilateral_upsample_pixel:',
     'py:func\\ reference\\ target\\ not\\ found:\\ depth_range',
     "ssao_ref.spec.bilateral.joint_bilateral_upsample_pixel: refers to depth_range, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``depth_range``"),
    ('docstring\\ of\\ ssao_ref\\.spec\\.dual_resolution\\.dual_resolution_spec:',
     'py:func\\ reference\\ target\\ not\\ found:\\ hbao_radius_clamps',
     "ssao_ref.spec.dual_resolution.dual_resolution_spec: refers to hbao_radius_clamps, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``hbao_radius_clamps``"),
    ('docstring\\ of\\ ssao_ref\\.spec\\.dual_resolution\\.dual_resolution_spec:',
     'py:data\\ reference\\ target\\ not\\ found:\\ UPSAMPLE',
     "ssao_ref.spec.dual_resolution.dual_resolution_spec: refers to UPSAMPLE, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``UPSAMPLE``"),
    ('docstring\\ of\\ ssao_ref\\.spec\\.dual_resolution\\.dual_resolution_spec:',
     'py:func\\ reference\\ target\\ not\\ found:\\ dual_resolution_pixel',
     "ssao_ref.spec.dual_resolution.dual_resolution_spec: refers to dual_resolution_pixel, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``dual_resolution_pixel``"),
    ('docstring\\ of\\ ssao_ref\\.spec\\.hbao_plus\\.texel_weights:',
     'py:func\\ reference\\ target\\ not\\ found:\\ _acos_antiderivative',
     'ssao_ref.spec.hbao_plus.texel_weights: refers to the private name _acos_antiderivative, which has no API page: write it as ``_acos_antiderivative`` (a literal), or make it public'),
    ('docstring\\ of\\ ssao_ref\\.spec\\.multilayer\\.best_choice:',
     'py:func\\ reference\\ target\\ not\\ found:\\ _choices_at',
     'ssao_ref.spec.multilayer.best_choice: refers to the private name _choices_at, which has no API page: write it as ``_choices_at`` (a literal), or make it public'),
    ('docstring\\ of\\ ssao_ref\\.study\\.run\\.estimand:',
     'py:data\\ reference\\ target\\ not\\ found:\\ RADIUS',
     "ssao_ref.study.run.estimand: refers to RADIUS, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``RADIUS``"),
    ('docstring\\ of\\ ssao_ref\\.study\\.run\\.quick_plan:',
     'py:data\\ reference\\ target\\ not\\ found:\\ QUICK_TARGET_STDERR',
     "ssao_ref.study.run.quick_plan: refers to QUICK_TARGET_STDERR, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``QUICK_TARGET_STDERR``"),
    ('docstring\\ of\\ ssao_ref\\.oracle\\.explain:',
     'py:mod\\ reference\\ target\\ not\\ found:\\ ssao_ref\\.spec',
     "ssao_ref.oracle.explain: refers to ssao_ref.spec, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``ssao_ref.spec``"),
    ('docstring\\ of\\ ssao_ref\\.raster\\.rasterizer:',
     'py:mod\\ reference\\ target\\ not\\ found:\\ ssao_ref\\.raster\\._setup',
     'ssao_ref.raster.rasterizer: refers to the private name ssao_ref.raster._setup, which has no API page: write it as ``ssao_ref.raster._setup`` (a literal), or make it public'),
    ('docstring\\ of\\ ssao_ref\\.raster\\.rasterizer:',
     'py:mod\\ reference\\ target\\ not\\ found:\\ ssao_ref\\.raster\\._clip',
     'ssao_ref.raster.rasterizer: refers to the private name ssao_ref.raster._clip, which has no API page: write it as ``ssao_ref.raster._clip`` (a literal), or make it public'),
    ('docstring\\ of\\ ssao_ref\\.raster\\.rasterizer:',
     'py:mod\\ reference\\ target\\ not\\ found:\\ ssao_ref\\.raster\\._stamp',
     'ssao_ref.raster.rasterizer: refers to the private name ssao_ref.raster._stamp, which has no API page: write it as ``ssao_ref.raster._stamp`` (a literal), or make it public'),
    ('docstring\\ of\\ ssao_ref\\.raster\\.rasterizer:',
     'py:mod\\ reference\\ target\\ not\\ found:\\ ssao_ref\\.raster\\._peel',
     'ssao_ref.raster.rasterizer: refers to the private name ssao_ref.raster._peel, which has no API page: write it as ``ssao_ref.raster._peel`` (a literal), or make it public'),
    ('docstring\\ of\\ ssao_ref\\.reference\\.qmc:',
     'py:data\\ reference\\ target\\ not\\ found:\\ _SOBOL_BUILTIN_LOG2',
     'ssao_ref.reference.qmc: refers to the private name _SOBOL_BUILTIN_LOG2, which has no API page: write it as ``_SOBOL_BUILTIN_LOG2`` (a literal), or make it public'),
    ('docstring\\ of\\ ssao_ref\\.reference\\.rays:',
     'py:attr\\ reference\\ target\\ not\\ found:\\ RayTuning\\.task_rays',
     "ssao_ref.reference.rays: refers to RayTuning.task_rays, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``RayTuning.task_rays``"),
    ('docstring\\ of\\ ssao_ref\\.reference\\.rays:',
     'py:data\\ reference\\ target\\ not\\ found:\\ _GEN_LOCK',
     'ssao_ref.reference.rays: refers to the private name _GEN_LOCK, which has no API page: write it as ``_GEN_LOCK`` (a literal), or make it public'),
    ('docstring\\ of\\ ssao_ref\\.reference\\.surface:',
     'py:attr\\ reference\\ target\\ not\\ found:\\ MeshSurface\\.matched',
     "ssao_ref.reference.surface: refers to MeshSurface.matched, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``MeshSurface.matched``"),
    ('docstring\\ of\\ ssao_ref\\.reference\\.surface:',
     'py:attr\\ reference\\ target\\ not\\ found:\\ MeshSurface\\.offset',
     "ssao_ref.reference.surface: refers to MeshSurface.offset, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``MeshSurface.offset``"),
    ('api/ssao_ref\\.spec\\.bilateral\\.rst:\\d+:<autosummary>',
     'py:func\\ reference\\ target\\ not\\ found:\\ depth_range',
     "ssao_ref.spec.bilateral (autosummary summary lines): refers to depth_range, which has no API page (not in its module's __all__): add it to __all__ with a docstring, or write it as ``depth_range``"),
    ('docstring\\ of\\ ssao_ref\\.spec\\.gtao:',
     'py:func\\ reference\\ target\\ not\\ found:\\ _pixel',
     'ssao_ref.spec.gtao: refers to the private name _pixel, which has no API page: write it as ``_pixel`` (a literal), or make it public'),
    ('docstring\\ of\\ ssao_ref\\.spec\\.hbao:',
     'py:func\\ reference\\ target\\ not\\ found:\\ _pixel',
     'ssao_ref.spec.hbao: refers to the private name _pixel, which has no API page: write it as ``_pixel`` (a literal), or make it public'),
    ('docstring\\ of\\ ssao_ref\\.spec\\.hbao_plus:',
     'py:func\\ reference\\ target\\ not\\ found:\\ _pixel',
     'ssao_ref.spec.hbao_plus: refers to the private name _pixel, which has no API page: write it as ``_pixel`` (a literal), or make it public'),
    ('docstring\\ of\\ ssao_ref\\.spec\\.reference:',
     'py:func\\ reference\\ target\\ not\\ found:\\ _candidates',
     'ssao_ref.spec.reference: refers to the private name _candidates, which has no API page: write it as ``_candidates`` (a literal), or make it public'),
    ('docstring\\ of\\ ssao_ref\\.spec\\.reference:',
     'py:data\\ reference\\ target\\ not\\ found:\\ _NORMAL_SCALE',
     'ssao_ref.spec.reference: refers to the private name _NORMAL_SCALE, which has no API page: write it as ``_NORMAL_SCALE`` (a literal), or make it public'),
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
