"""ssao-ref: the reference that screen-space ambient occlusion implementations are checked against.

Conventions (binding for every module): eye space is right-handed, OpenGL style (the camera
looks down -Z, +Y up); ``depth`` is the positive linear eye depth ``-z_eye``, ``inf`` where
empty; images are ``(H, W)`` indexed ``[y, x]`` with row 0 at the top; every AO array holds
*occlusion* (0 open, 1 fully blocked); angles in the public API are degrees named ``*_deg``.
"""

from .methods.bilateral import BlurParams, bilateral, cross_bilateral, joint_bilateral_upsample
from .methods.dual_resolution import DualResolution, DualResolutionParams, dual_resolution_ao
from .methods.gtao import GTAOParams, GTAOResult, gtao
from .methods.hbao import HBAOParams, hbao
from .methods.hbao_plus import HBAOPlusParams, hbao_plus
from .oracle.bent_verdict import BentVerdict, bent_normal_verdict
from .oracle.buffers import (
    read_ao,
    read_camera,
    read_depth,
    read_image,
    read_normals,
    write_exr,
    write_image,
)
from .oracle.explain import Explanation, explain
from .oracle.metrics import (
    BentComparison,
    CandidateWarning,
    Comparison,
    Figures,
    compare,
    compare_bent_normals,
    compare_bent_result,
    compare_result,
    matching_reference,
)
from .oracle.verdict import (
    HBAOLimit,
    HBAOSpread,
    MethodLimit,
    MethodSpread,
    Verdict,
    gtao_limit,
    gtao_spread,
    hbao_limit,
    hbao_plus_limit,
    hbao_plus_spread,
    hbao_spread,
    method_limit,
    method_spread,
    same_method_verdict,
)
from .pipeline.graph import Pipeline, Result, Stage, StageRun
from .pipeline.stages import render
from .raster.depth import gbuffer_from_depth
from .raster.gbuffer import GBuffer
from .raster.rasterizer import DegenerateTriangleWarning, GBufferParams, rasterize
from .reference.estimator import (
    ReferenceAO,
    ReferenceParams,
    heightfield_mesh,
    reference_ao,
    reference_ao_at,
)
from .scene.camera import Camera
from .scene.scenes import Scene, builtin_scene, builtin_scene_names, load_scene, parse_scene

__all__ = [
    "BlurParams",
    "GBufferParams",
    "ReferenceParams",
    "Camera",
    "DegenerateTriangleWarning",
    "DualResolution",
    "DualResolutionParams",
    "GBuffer",
    "HBAOParams",
    "GTAOParams",
    "GTAOResult",
    "HBAOPlusParams",
    "ReferenceAO",
    "Pipeline",
    "Result",
    "Scene",
    "Stage",
    "StageRun",
    "bilateral",
    "builtin_scene",
    "builtin_scene_names",
    "cross_bilateral",
    "dual_resolution_ao",
    "gbuffer_from_depth",
    "hbao",
    "gtao",
    "hbao_plus",
    "heightfield_mesh",
    "joint_bilateral_upsample",
    "load_scene",
    "parse_scene",
    "rasterize",
    "reference_ao",
    "reference_ao_at",
    "render",
    # the oracle: metrics, and buffers from other implementations' files
    "read_ao",
    "read_camera",
    "read_depth",
    "read_image",
    "read_normals",
    "write_exr",
    "write_image",
    "Comparison",
    "Figures",
    "compare",
    "compare_result",
    "BentComparison",
    "compare_bent_normals",
    "compare_bent_result",
    "matching_reference",
    # the same-method verdict and the method's own limit
    "CandidateWarning",
    "HBAOLimit",
    "HBAOSpread",
    "MethodLimit",
    "MethodSpread",
    "Verdict",
    "gtao_limit",
    "gtao_spread",
    "hbao_limit",
    "hbao_plus_limit",
    "hbao_plus_spread",
    "hbao_spread",
    "method_limit",
    "method_spread",
    "same_method_verdict",
    "BentVerdict",
    "bent_normal_verdict",
    # one pixel through the specifications
    "Explanation",
    "explain",
]
__version__ = "0.1.0"
