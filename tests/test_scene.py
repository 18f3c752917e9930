import filecmp
from pathlib import Path

import numpy as np
import pytest
import trimesh

from ssao_ref import builtin_scene, builtin_scene_names, load_scene, rasterize
from ssao_ref.testing.invariants import check_gbuffer

REPO = Path(__file__).resolve().parents[1]
REQUIRED = {"default", "corner", "sphere-on-plane", "cornell-box", "stairs", "colonnade", "thin-rods", "grazing-floor"}


def test_builtin_scenes_include_the_required_ones_and_all_load():
    names = set(builtin_scene_names())
    assert REQUIRED <= names
    for name in names:
        scene = builtin_scene(name)
        assert scene.name == name and len(scene.mesh.faces) > 0 and scene.description
        gb = rasterize(scene.mesh, scene.camera.resized(64, 48), layers=2)
        check_gbuffer(gb)
        assert (gb.face[0] >= 0).mean() > 0.3, f"{name}: the camera sees little of the scene"


def test_builtin_scenes_are_mirrored_under_data_scenes():
    pkg = REPO / "ssao_ref" / "scene" / "builtin"
    data = REPO / "data" / "scenes"
    pkg_names = sorted(p.name for p in pkg.glob("*.toml"))
    assert pkg_names == sorted(p.name for p in data.glob("*.toml"))
    for name in pkg_names:
        assert filecmp.cmp(pkg / name, data / name, shallow=False), f"{name} differs"


def test_thin_rods_are_thinner_than_two_pixels():
    scene = builtin_scene("thin-rods")
    cam = scene.camera
    # the rods are thin in two directions (a plane is thin in one only)
    rods = [f for f in scene.mesh.split(only_watertight=False) if np.sort(f.extents)[1] < 0.05]
    assert len(rods) == 8
    for rod in rods:
        depth = -(cam.eye_from_world @ np.append(rod.centroid, 1))[2]
        assert rod.extents.min() / depth * cam.focal_px < 2.0


def write(tmp_path, text, name="scene.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_load_scene_builds_primitives_with_transforms(tmp_path):
    p = write(tmp_path, """
[camera]
width = 32
height = 24
eye = [0, 0, 5]
target = [0, 0, 0]

[[mesh]]
primitive = "box"
extents = [2, 1, 1]
scale = 0.5
rotate_deg = [0, 90, 0]
translate = [1, 2, 3]

[effects.gbuffer]
layers = 2
""")
    scene = load_scene(p)
    assert scene.name == "scene"
    assert (scene.camera.width, scene.camera.height) == (32, 24)
    # extents [2,1,1] * 0.5 = [1, .5, .5], turned 90 deg about y -> [.5, .5, 1], centred at (1,2,3)
    np.testing.assert_allclose(scene.mesh.bounds, [[0.75, 1.75, 2.5], [1.25, 2.25, 3.5]], atol=1e-12)
    assert scene.effects == {"gbuffer": {"layers": 2}}


def test_load_scene_loads_a_mesh_file_relative_to_the_scene(tmp_path):
    (tmp_path / "meshes").mkdir()
    trimesh.creation.icosphere(subdivisions=1).export(tmp_path / "meshes" / "ball.obj")
    p = write(tmp_path, '[[mesh]]\nfile = "meshes/ball.obj"\ntranslate = [0, 0, -3]\n')
    scene = load_scene(p)
    assert len(scene.mesh.faces) == 80
    np.testing.assert_allclose(scene.mesh.bounds[:, 2], [-4, -2], atol=1e-6)


@pytest.mark.parametrize(
    "text, match",
    [
        ("[[mesh]]\nprimitive = 'box'\nextens = [1, 1, 1]\n", r"mesh\[0\]\.extens: unknown key"),
        ("[[mesh]]\nprimitive = 'box'\nextents = 'big'\n", r"mesh\[0\]\.extents must be"),
        ("[[mesh]]\nprimitive = 'sphere'\nradius = -1\n", r"mesh\[0\]\.radius must be > 0"),
        ("[[mesh]]\nprimitive = 'cone'\n", r"mesh\[0\]\.primitive must be one of"),
        ("[[mesh]]\nprimitive = 'box'\nfile = 'a.obj'\n", "exactly one of"),
        ("[[mesh]]\nprimitve = 'box'\n", r"exactly one of .* it has 'primitve' \(is 'primitve' a "
                                         r"misspelling of 'primitive'\?\)"),
        ("[camera]\nwidht = 3\n[[mesh]]\nprimitive = 'box'\n", r"camera\.widht: unknown key"),
        ("[camera]\nwidth = 3.5\n[[mesh]]\nprimitive = 'box'\n", r"camera\.width must be an integer"),
        ("[camera]\nwidth = 100000\nheight = 100000\n[[mesh]]\nprimitive = 'box'\n", "camera: .*width"),
        ("[camera]\nfov_y_deg = 200\n[[mesh]]\nprimitive = 'box'\n", "fov_y_deg"),
        ("[[mesh]]\nprimitive = 'box'\n[effects.gbufer]\n", "unknown effect 'gbufer'"),
        ("[[mesh]]\nprimitive = 'box'\n[effects.gbuffer]\nlayer = 2\n", r"effects\.gbuffer\.layer: unknown key"),
        ("[[mesh]]\nprimitive = 'box'\n[effects.gbuffer]\nlayers = 'two'\n", r"effects\.gbuffer\.layers must be int"),
        ("[[mesh]]\nprimitive = 'box'\n[effects.gbuffer]\nlayers = 0\n", r"effects\.gbuffer: layers must be >= 1"),
        ("colour = 'red'\n[[mesh]]\nprimitive = 'box'\n", "unknown key 'colour'"),
        ("[camera]\n", "no \\[\\[mesh\\]\\]"),
        ("[[mesh]\nprimitive = 'box'\n", "not valid TOML"),
        ("[[mesh]]\nfile = '/etc/passwd'\n", "absolute path"),
        ("[[mesh]]\nfile = '../outside.obj'\n", "leaves the scene's folder"),
        ("[[mesh]]\nfile = 'missing.obj'\n", "no such file"),
        ("[[mesh]]\nprimitive = 'torus'\nmajor_radius = 0.1\nminor_radius = 0.2\n", "minor_radius"),
    ],
)
def test_load_scene_errors_name_the_key(tmp_path, text, match):
    sub = tmp_path / "scene_dir"
    sub.mkdir()
    (tmp_path / "outside.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(ValueError, match=match):
        load_scene(write(sub, text))


def test_load_scene_rejects_missing_and_unloadable_files(tmp_path):
    with pytest.raises(ValueError, match="scene file not found"):
        load_scene(tmp_path / "nope.toml")
    (tmp_path / "junk.obj").write_text("this is not a mesh\n")
    with pytest.raises(ValueError, match="junk.obj"):
        load_scene(write(tmp_path, "[[mesh]]\nfile = 'junk.obj'\n"))


def test_builtin_scene_unknown_name():
    with pytest.raises(ValueError, match="unknown built-in scene 'nope'"):
        builtin_scene("nope")


def test_scene_with_size_changes_only_the_resolution():
    scene = builtin_scene("corner")
    small = scene.with_size(40, 30)
    assert (small.camera.width, small.camera.height) == (40, 30)
    assert small.camera.fov_y_deg == scene.camera.fov_y_deg and small.mesh is scene.mesh
