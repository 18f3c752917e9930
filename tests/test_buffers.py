import struct
import zlib

import imageio.v3 as iio
import numpy as np
import pytest
import tifffile

from ssao_ref.oracle.buffers import (
    read_ao,
    read_depth,
    read_image,
    read_normals,
    write_exr,
    write_image,
)


def _depth(shape=(12, 17), seed=0):
    d = np.random.default_rng(seed).uniform(0.5, 40.0, shape).astype(np.float32)
    d[0, :3] = np.inf  # empty pixels survive float formats
    return d


@pytest.mark.parametrize("suffix", [".npy", ".npz", ".exr", ".pfm", ".tiff", ".tif"])
def test_float_formats_round_trip_exactly(tmp_path, suffix):
    d = _depth()
    p = tmp_path / f"d{suffix}"
    write_image(p, d, bits=32, key="depth")
    back = read_depth(p)
    assert back.dtype == np.float32 and back.shape == d.shape
    assert np.array_equal(back, d)


@pytest.mark.parametrize("suffix", [".npy", ".npz", ".exr", ".pfm"])
def test_float_rgb_round_trips(tmp_path, suffix):
    n = np.random.default_rng(1).normal(size=(9, 11, 3)).astype(np.float32)
    p = tmp_path / f"n{suffix}"
    write_image(p, n, key="normal")
    assert np.array_equal(read_normals(p), n)


@pytest.mark.parametrize("suffix", [".png", ".tiff"])
@pytest.mark.parametrize("bits", [8, 16])
def test_unorm_formats_round_trip_to_the_quantisation_step(tmp_path, suffix, bits):
    ao = np.random.default_rng(2).random((10, 13))
    p = tmp_path / f"ao{suffix}"
    write_image(p, ao, bits=bits)
    back = read_ao(p)
    step = 1.0 / (2**bits - 1)
    # rounding to the nearest code: at most half a step (plus float32 rounding of the result)
    assert np.max(np.abs(back - ao)) <= step / 2 + 1e-7
    # the stored codes are exactly the rounded values
    raw = iio.imread(p) if suffix == ".png" else tifffile.imread(p)
    assert raw.dtype == (np.uint8 if bits == 8 else np.uint16)
    assert np.array_equal(raw, np.round(ao * (2**bits - 1)))


@pytest.mark.parametrize("bits", [8, 16])
def test_png_normals_round_trip_through_unorm(tmp_path, bits):
    rng = np.random.default_rng(3)
    n = rng.normal(size=(6, 7, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    p = tmp_path / "n.png"
    write_image(p, n * 0.5 + 0.5, bits=bits)
    back = read_normals(p)
    # one code is 2 / (2**bits - 1) in [-1, 1]; rounding costs half of it
    assert np.max(np.abs(back - n)) <= 1.0 / (2**bits - 1) + 1e-6


def _png_with_filters(a: np.ndarray, filters) -> bytes:
    """A 16-bit RGB PNG whose rows use the given filter types (0-4), per the PNG spec."""
    h, w, c = a.shape
    bpp = 2 * c
    x = a.astype(">u2").view(np.uint8).reshape(h, -1).astype(np.int64)
    out = []
    for y in range(h):
        cur = x[y]
        prev = x[y - 1] if y else np.zeros_like(cur)
        left = np.concatenate([np.zeros(bpp, np.int64), cur[:-bpp]])
        upleft = np.concatenate([np.zeros(bpp, np.int64), prev[:-bpp]])
        f = filters[y % len(filters)]
        if f == 0:
            pred = 0
        elif f == 1:
            pred = left
        elif f == 2:
            pred = prev
        elif f == 3:
            pred = (left + prev) >> 1
        else:
            p = left + prev - upleft
            pa, pb, pc = abs(p - left), abs(p - prev), abs(p - upleft)
            pred = np.where((pa <= pb) & (pa <= pc), left, np.where(pb <= pc, prev, upleft))
        out.append(bytes([f]) + ((cur - pred) & 255).astype(np.uint8).tobytes())

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", w, h, 16, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"".join(out)))
            + chunk(b"IEND", b""))


def test_16_bit_colour_png_decodes_every_filter_type(tmp_path):
    a = (np.random.default_rng(4).random((10, 9, 3)) * 65535).astype(np.uint16)
    p = tmp_path / "f.png"
    p.write_bytes(_png_with_filters(a, [0, 1, 2, 3, 4]))
    assert np.array_equal(read_image(p), a / np.float32(65535))


def test_16_bit_colour_png_from_another_encoder(tmp_path):
    cv2 = pytest.importorskip("cv2")
    a = (np.random.default_rng(5).random((20, 31, 3)) * 65535).astype(np.uint16)
    p = tmp_path / "cv.png"
    cv2.imwrite(str(p), a[..., ::-1])  # OpenCV stores BGR
    assert np.array_equal(read_image(p) * 65535, a.astype(np.float32))


def test_exr_channels_and_layers(tmp_path):
    d = _depth((5, 6))
    n = np.random.default_rng(6).normal(size=(5, 6, 3)).astype(np.float32)
    p = tmp_path / "r.exr"
    write_exr(p, {"depth": d, "normal": n, "hbao_occlusion": np.zeros_like(d)})
    assert np.array_equal(read_depth(p), d)  # "depth" is the default key of a depth read
    assert np.array_equal(read_normals(p), n)  # the only vector layer
    assert np.array_equal(read_image(p, key="normal.Y"), n[..., 1])
    with pytest.raises(ValueError, match="has no channel 'nope'; it has: "):
        read_image(p, key="nope")
    with pytest.raises(ValueError, match="name one with a key"):
        read_ao(p)
    write_exr(p, {"depth": d}, half=True)
    assert np.allclose(read_depth(p), d, rtol=2**-11)  # half: 11 significant bits


def test_npz_stack_gives_layer_0_and_key_is_checked(tmp_path):
    d = np.stack([_depth(), _depth(seed=1)])
    p = tmp_path / "result.npz"
    np.savez(p, depth=d, other=np.zeros(3))
    assert np.array_equal(read_depth(p), d[0])
    assert np.array_equal(read_depth(p, key="depth"), d[0])
    with pytest.raises(ValueError, match="no array 'dpth'"):
        read_depth(p, key="dpth")
    with pytest.raises(ValueError, match="applies only to .npz and .exr"):
        np.save(tmp_path / "a.npy", d[0])
        read_depth(tmp_path / "a.npy", key="depth")


def test_flip_y_turns_rows_over(tmp_path):
    d = _depth()
    for suffix in (".npy", ".exr", ".png"):
        p = tmp_path / f"x{suffix}"
        img = np.clip(d / 50, 0, 1) if suffix == ".png" else d
        write_image(p, img, bits=16)
        assert np.array_equal(read_image(p, flip_y=True), read_image(p)[::-1])


def test_pfm_is_stored_bottom_row_first(tmp_path):
    a = np.arange(6, dtype=np.float32).reshape(2, 3)
    p = tmp_path / "a.pfm"
    write_image(p, a)
    raw = p.read_bytes()
    assert raw.startswith(b"Pf\n3 2\n-1.0\n")
    assert np.frombuffer(raw[-24:], "<f4").tolist() == [3, 4, 5, 0, 1, 2]
    # a big-endian PFM (positive scale) written by hand
    p.write_bytes(b"Pf\n3 2\n1.0\n" + a[::-1].astype(">f4").tobytes())
    assert np.array_equal(read_image(p), a)


def test_rgb_ao_with_equal_channels_is_one_channel_and_unequal_is_refused(tmp_path):
    ao = np.random.default_rng(7).random((4, 5))
    p = tmp_path / "ao.png"
    write_image(p, np.repeat(ao[..., None], 3, axis=-1), bits=8)
    assert read_ao(p).shape == (4, 5)
    rgb = np.random.default_rng(8).random((4, 5, 3))
    write_image(p, rgb, bits=8)
    with pytest.raises(ValueError, match="3 colour channels that differ"):
        read_ao(p)


@pytest.mark.parametrize(
    "name, content, match",
    [
        ("x.exr", b"not an exr", "not an OpenEXR file"),
        ("x.png", b"not a png", "not a PNG file"),
        ("x.pfm", b"P6\n1 1\n255\n", "not a PFM file"),
        ("x.pfm", b"Pf\n4 4\n-1.0\n\x00\x00", "truncated"),
        ("x.npy", b"garbage", "cannot read .* as NPY"),
        ("x.npz", b"garbage", "cannot read .* as NPZ"),
        ("x.tiff", b"garbage", "cannot read .* as TIFF"),
        ("x.jpg", b"", "unknown image format '.jpg'"),
    ],
)
def test_bad_files_give_one_line_value_errors_naming_the_file(tmp_path, name, content, match):
    p = tmp_path / name
    p.write_bytes(content)
    with pytest.raises(ValueError, match=match) as info:
        read_image(p)
    assert str(p) in str(info.value) and "\n" not in str(info.value)


def test_missing_file_and_bad_writes(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        read_image(tmp_path / "none.exr")
    with pytest.raises(ValueError, match=r"values in \[0, 1\]"):
        write_image(tmp_path / "a.png", np.full((2, 2), 1.5))
    with pytest.raises(ValueError, match="bits must be 8 or 16"):
        write_image(tmp_path / "a.png", np.zeros((2, 2)), bits=32)
    with pytest.raises(ValueError, match="has shape"):
        write_exr(tmp_path / "a.exr", {"a": np.zeros((2, 2)), "b": np.zeros((3, 2))})
    assert not list(tmp_path.iterdir())  # nothing half-written


# ------------------------------------------------------------------------------ cameras
def _gl(fov_deg, aspect, n, f):
    t = np.tan(np.radians(fov_deg) / 2)
    p = np.zeros((4, 4))
    p[0, 0], p[1, 1], p[3, 2] = 1 / (t * aspect), 1 / t, -1.0
    p[2, 2], p[2, 3] = -(f + n) / (f - n), -2 * f * n / (f - n)
    return p


def _d3d(fov_deg, aspect, n, f):
    p = _gl(fov_deg, aspect, n, f)
    p[2, 2], p[2, 3] = f / (n - f), n * f / (n - f)
    return p


@pytest.mark.parametrize("maker, convention", [(_gl, "opengl"), (_d3d, "direct3d")])
def test_camera_from_projection_recovers_fov_near_far(maker, convention):
    from ssao_ref.oracle.buffers import camera_from_projection

    p = maker(50.0, 64 / 48, 0.25, 80.0)
    c = camera_from_projection(p, 64, 48, convention=convention)
    assert c["fov_y_deg"] == pytest.approx(50.0, rel=1e-12)
    assert c["near"] == pytest.approx(0.25, rel=1e-12) and c["far"] == pytest.approx(80.0, rel=1e-12)
    # left-handed (looking down +Z): the z column flips sign, the camera is the same
    lh = p.copy()
    lh[:, 2] *= -1
    assert camera_from_projection(lh, 64, 48, convention=convention) == pytest.approx(c)
    # the wrong convention gives a different (or no) near plane
    other = "direct3d" if convention == "opengl" else "opengl"
    try:
        wrong = camera_from_projection(p, 64, 48, convention=other)
        assert wrong["near"] != pytest.approx(0.25)
    except ValueError as exc:
        assert "near" in str(exc)


def test_camera_from_projection_infinite_far_and_the_camera_own_matrix():
    from ssao_ref import Camera
    from ssao_ref.oracle.buffers import camera_from_projection

    cam = Camera(32, 20, fov_y_deg=75.0, near=0.5, far=np.inf)
    c = camera_from_projection(cam.ndc_from_eye, 32, 20)
    assert c["far"] == np.inf and c["near"] == pytest.approx(0.5)


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda p: p.__setitem__((0, 2), 0.01), r"P\[0\]\[2\] = 0.01"),
        (lambda p: p.__setitem__((1, 2), -0.02), r"P\[1\]\[2\] = -0.02"),
        (lambda p: p.__setitem__((0, 0), p[0, 0] * 1.1), "square pixels"),
        (lambda p: p.__setitem__((1, 1), -p[1, 1]), "no mirrored axis"),
        (lambda p: p.__setitem__((3, 2), 0.0), "P\\[3\\]\\[2\\]"),
        (lambda p: p.__setitem__(slice(None), p.T.copy()), "transposed"),
        (lambda p: p.__setitem__((2, 3), -p[2, 3]), "not 0 < near < far"),
    ],
)
def test_camera_from_projection_refuses_what_a_camera_cannot_be(edit, match):
    from ssao_ref.oracle.buffers import camera_from_projection

    p = _gl(60.0, 4 / 3, 0.1, 100.0)
    edit(p)
    with pytest.raises(ValueError, match=match):
        camera_from_projection(p, 64, 48)


def test_read_camera_with_projection_and_view(tmp_path):
    import json

    from ssao_ref import Camera
    from ssao_ref.oracle.buffers import read_camera

    ref = Camera(40, 30, fov_y_deg=55.0, near=0.2, far=30.0, eye=(1.0, 2.0, 3.0), target=(0.0, 0.5, 0.0))
    (tmp_path / "c.json").write_text(json.dumps({"width": 40, "height": 30, "projection": ref.ndc_from_eye.tolist()}))
    (tmp_path / "v.toml").write_text("world_from_eye = " + json.dumps(ref.world_from_eye.tolist()) + "\n")
    cam = read_camera(tmp_path / "c.json", view=tmp_path / "v.toml")
    np.testing.assert_allclose(cam.world_from_eye, ref.world_from_eye, atol=1e-12)
    np.testing.assert_allclose(cam.ndc_from_eye, ref.ndc_from_eye, rtol=1e-12)
    scaled = ref.world_from_eye.copy()
    scaled[:3, :3] *= 2
    (tmp_path / "v.toml").write_text("world_from_eye = " + json.dumps(scaled.tolist()) + "\n")
    with pytest.raises(ValueError, match="rotation and a translation"):
        read_camera(tmp_path / "c.json", view=tmp_path / "v.toml")
    (tmp_path / "c.toml").write_text("[camera]\nwidth = 8\nheight = 8\nfar = inf\n")
    assert read_camera(tmp_path / "c.toml").far == np.inf


def test_flip_y_of_a_layer_stack_flips_rows_not_layers(tmp_path):
    stack = np.stack([_depth(seed=0), _depth(seed=1)])
    np.save(tmp_path / "s.npy", stack)
    assert np.array_equal(read_image(tmp_path / "s.npy", flip_y=True), stack[:, ::-1])
    assert np.array_equal(read_depth(tmp_path / "s.npy", flip_y=True), stack[0, ::-1])


def test_written_files_are_readable_like_open_makes_them(tmp_path):
    """write_atomic's temporary file is 0600 (mkstemp); the file in place gets open's mode."""
    import os

    from ssao_ref.oracle.buffers import write_atomic

    write_atomic(tmp_path / "a.bin", b"x")
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "a.bin").stat().st_mode & 0o777 == 0o666 & ~mask


def test_entry_points_name_a_wrong_type_instead_of_failing_inside(tmp_path):
    import ssao_ref

    cam = ssao_ref.Camera(4, 3)
    with pytest.raises(ValueError, match="camera must be a ssao_ref.Camera, got NoneType"):
        ssao_ref.GBuffer(np.ones((1, 3, 4)), np.zeros((1, 3, 4, 3)), np.zeros((1, 3, 4, 3)),
                         np.zeros((1, 3, 4), np.int32), None)
    with pytest.raises(ValueError, match="depth must be a NumPy array, got list"):
        ssao_ref.GBuffer([1.0], np.zeros((1, 3, 4, 3)), np.zeros((1, 3, 4, 3)),
                         np.zeros((1, 3, 4), np.int32), cam)
    with pytest.raises(ValueError, match="path must be a file name"):
        ssao_ref.load_scene(None)
    with pytest.raises(FileNotFoundError, match=r"its folder does not exist: '.*missing/a\.png'"):
        ssao_ref.write_image(tmp_path / "missing" / "a.png", np.zeros((2, 2)))


def test_compare_names_a_reference_that_is_no_result_npz(tmp_path, capsys):
    from ssao_ref.cli import main

    np.save(tmp_path / "one.npy", np.zeros(3))
    np.savez(tmp_path / "pickled.npz", a=np.array([{"a": 1}], dtype=object))
    np.save(tmp_path / "cand.npy", np.zeros((3, 4)))
    for name, why in (("one.npy", "holds one array"), ("pickled.npz", "Python objects")):
        assert main(["compare", str(tmp_path / "cand.npy"), "--reference",
                     str(tmp_path / name)]) == 2
        assert why in capsys.readouterr().err


def test_a_file_set_is_renamed_whole_with_an_interrupt_held_off(tmp_path, monkeypatch):
    # Ctrl-C arriving while the staged files are renamed waits until all are: the set is whole
    import os
    import signal

    from ssao_ref.oracle import buffers

    real_replace, sent = os.replace, []

    def replace_and_interrupt(src, dst):
        if not sent:
            sent.append(1)
            os.kill(os.getpid(), signal.SIGINT)  # pending until the renames are done
        real_replace(src, dst)

    monkeypatch.setattr(buffers.os, "replace", replace_and_interrupt)
    files = buffers.FileSet()
    for name in ("a", "b", "c"):
        files.add(tmp_path / name, name.encode())
    with pytest.raises(KeyboardInterrupt):
        files.commit()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b", "c"]
    assert (tmp_path / "c").read_bytes() == b"c"
