"""Reading and writing image buffers: depth, normals and AO from other implementations' files.

Formats, by file suffix:

==========  ===========================================================================
suffix      what is read / written
==========  ===========================================================================
``.npy``    one array, any float or integer dtype
``.npz``    one array by ``key`` (default: the only one, or the role's usual name)
``.exr``    OpenEXR (the ``OpenEXR`` package), float32/float16 channels; ``key`` names
            a channel or a layer (``normal`` -> ``normal.X``, ``normal.Y``, ``normal.Z``)
``.pfm``    portable float map, grey (``Pf``) or RGB (``PF``), either byte order
``.tif``    ``.tiff``: 32-bit float, or 16/8-bit unsigned (tifffile)
``.png``    16-bit or 8-bit unsigned, grey or RGB(A) (imageio)
==========  ===========================================================================

Unsigned integer images are UNORM, as a GPU stores them: ``value / (2**bits - 1)`` in
``[0, 1]`` (a 16-bit depth PNG is therefore a D16 window depth; an 8-bit normal map is
decoded with ``2 u - 1``). Float images are read as they are (float16 as float32, except by
:func:`read_depth_stored`, which keeps a depth buffer's storage: its precision). Images are returned with row 0 at
the top (PFM, stored bottom row first, is turned over by its own convention); ``flip_y=True``
turns the result over once more, for a buffer read back from OpenGL (bottom-left origin).

Every writer writes to a temporary name in the target folder and renames it into place
(:func:`ssao_ref.oracle.buffers.write_atomic`). Errors are :class:`ValueError` with one line that names
the file.
"""

from __future__ import annotations

import io
import os
import struct
import tempfile
import warnings
import zipfile
import zlib
from pathlib import Path
from typing import NamedTuple

import numpy as np

__all__ = [
    "write_atomic",
    "FileSet",
    "FlipWarning",
    "IMAGE_SUFFIXES",
    "camera_from_projection",
    "read_camera",
    "read_ao",
    "read_depth",
    "read_depth_stored",
    "StoredDepth",
    "read_image",
    "read_normals",
    "write_exr",
    "write_image",
]


def _file_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


#: The mode of written files: what ``open`` would give (0666 less the umask, read at import).
_FILE_MODE = _file_mode()


class FlipWarning(UserWarning):
    """A flip that is probably one too many (``flip_y`` on a format that is bottom-up already)."""


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then rename.

    A reader never sees a half-written file, and an interrupted write leaves none behind.

    Parameters
    ----------
    path : str or Path
        The file written (its folder must exist).
    data : bytes
        The file's whole content.
    """
    with FileSet() as files:  # (one file: staged, then renamed)
        files.add(path, data)


class FileSet:
    """Files written as one set: each is staged under a temporary name in its folder, and
    :meth:`commit` renames them all at once (Ctrl-C is held off while it does); an error
    or an interrupt before that leaves every earlier file as it was, and :meth:`discard`
    removes the temporaries. As a context manager it commits on success and discards on an
    exception.

    So an output folder never holds part of a run's files beside another run's (a new
    ``result.npz`` next to the old pictures), and a run that fails writes nothing.

    Examples
    --------
    >>> import os, tempfile
    >>> d = tempfile.mkdtemp()
    >>> with FileSet() as files:
    ...     files.add(os.path.join(d, "a.txt"), b"a")
    ...     files.add(os.path.join(d, "b.txt"), b"b")
    >>> sorted(os.listdir(d))
    ['a.txt', 'b.txt']
    """

    def __init__(self):
        self._staged: list[tuple[Path, Path]] = []

    def add(self, path, data: bytes) -> None:
        """Stage ``data`` as the content of ``path`` (its folder must exist).

        Parameters
        ----------
        path : str or Path
            The file.
        data : bytes
            Its whole content.
        """
        path = Path(path)
        if not path.parent.is_dir():
            raise FileNotFoundError(2, "its folder does not exist", str(path))
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        self._staged.append((Path(tmp), path))
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fchmod(f.fileno(), _FILE_MODE)
            os.fsync(f.fileno())

    def add_written(self, path, write) -> None:
        """Stage the file ``write(temporary_path)`` writes as ``path``.

        Parameters
        ----------
        path : str or Path
            The file.
        write : callable
            Writes the whole file to the path it is given (e.g. :func:`write_exr`).
        """
        path = Path(path)
        if not path.parent.is_dir():
            raise FileNotFoundError(2, "its folder does not exist", str(path))
        tmp = _temp_path(path)
        self._staged.append((tmp, path))
        write(tmp)
        os.chmod(tmp, _FILE_MODE)

    @property
    def paths(self) -> list[Path]:
        """The names of the files staged so far."""
        return [path for _, path in self._staged]

    def commit(self) -> list[Path]:
        """Rename every staged file to its name; return the names.

        Returns
        -------
        list of Path
            The files written.
        """
        for _, path in self._staged:
            if path.is_dir():  # before any rename: the set stays whole
                self.discard()
                raise IsADirectoryError(21, "Is a directory", str(path))
        import signal
        import threading

        # Ctrl-C is held off while renaming: its handler only notes it, and the interrupt is
        # raised once every file has its name (Python runs signal handlers in the main thread)
        hold = threading.current_thread() is threading.main_thread()
        noted = []
        if hold:
            previous = signal.signal(signal.SIGINT, lambda signum, frame: noted.append(signum))
        try:
            for i, (tmp, path) in enumerate(self._staged):
                try:
                    os.replace(tmp, path)
                except OSError as exc:  # (a disk gone: the rest stay unwritten, not left as
                    self._staged = self._staged[i:]  # temporaries)
                    self.discard()
                    raise OSError(exc.errno, exc.strerror, str(path)) from None
        finally:
            if hold:
                signal.signal(signal.SIGINT, previous)
        done, self._staged = [path for _, path in self._staged], []
        if noted:
            if callable(previous):
                previous(signal.SIGINT, None)  # (Python's default raises KeyboardInterrupt)
            elif previous != signal.SIG_IGN:
                raise KeyboardInterrupt
        return done

    def discard(self) -> None:
        """Remove the staged temporaries (the named files are untouched)."""
        for tmp, _ in self._staged:
            try:
                tmp.unlink()
            except FileNotFoundError:
                pass
        self._staged = []

    def __enter__(self) -> FileSet:
        return self

    def __exit__(self, kind, value, tb) -> None:
        if kind is None:
            self.commit()
        else:
            self.discard()


#: The file suffixes :func:`read_image` and :func:`write_image` know.
IMAGE_SUFFIXES = (".npy", ".npz", ".exr", ".pfm", ".tif", ".tiff", ".png")

#: The first four bytes of every OpenEXR file (checked before the library is asked, so that a
#: file of another kind gets our one-line message rather than the library's diagnostics).
_EXR_MAGIC = b"\x76\x2f\x31\x01"

#: Keys tried, in order, when no ``key`` is given and a file holds several arrays/channels.
_DEFAULT_KEYS = {
    "depth": ("depth", "Z", "Y", "R"),
    "ao": ("occlusion", "visibility", "ao", "AO", "Y", "R"),
    "normals": ("normal", "N", "RGB"),
}


def _suffix(path: Path) -> str:
    s = path.suffix.lower()
    if s not in IMAGE_SUFFIXES:
        raise ValueError(
            f"{str(path)!r}: unknown image format {path.suffix or '(no suffix)'!r}; "
            f"known: {', '.join(IMAGE_SUFFIXES)}"
        )
    return s


# ------------------------------------------------------------------------------ readers
def read_image(path, *, key: str | None = None, flip_y: bool = False, role: str | None = None) -> np.ndarray:
    """Read an image buffer: ``(H, W)`` or ``(H, W, C)`` (``.npy``/``.npz``: any shape).

    Parameters
    ----------
    path : str or Path
        The file; its suffix picks the format (:data:`IMAGE_SUFFIXES`).
    key : str, optional
        The array of an ``.npz`` or the channel (or layer, ``normal`` for ``normal.X/Y/Z``)
        of an ``.exr``. Default: the only one there is, else the first of the role's usual
        names present (``depth``: depth, Z, Y, R; ``ao``: occlusion, visibility, ao, AO, Y,
        R; ``normals``: normal, N, RGB).
    flip_y : bool
        Turn the image upside down (for OpenGL's bottom-left origin).
    role : {"depth", "ao", "normals"}, optional
        Only picks the default key.

    Returns
    -------
    ndarray
        float32 (float64 or float16 input keeps its float dtype, except float16 -> float32);
        unsigned integers scaled to ``[0, 1]`` (UNORM).

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> write_image(os.path.join(d, "ao.png"), np.array([[0.0, 1.0]]), bits=16)
    >>> read_image(os.path.join(d, "ao.png")).tolist()
    [[0.0, 1.0]]
    """
    path = Path(path)
    a = _to_float(_read_raw(path, key, role), path)
    return _flip_rows(a, path, flip_y)


def _read_raw(path: Path, key, role) -> np.ndarray:
    """The file's array as stored (its own dtype), row 0 at the top (PFM turned over)."""
    suffix = _suffix(path)
    if not path.is_file():
        raise ValueError(f"no such file: {str(path)!r}")
    try:
        if suffix == ".npy":
            a = np.load(path, allow_pickle=False)
        elif suffix == ".npz":
            a = _read_npz(path, key, role)
        elif suffix == ".exr":
            a = _read_exr(path, key, role)
        elif suffix == ".pfm":
            a = _read_pfm(path)
        elif suffix in (".tif", ".tiff"):
            import tifffile

            a = tifffile.imread(path)
        else:
            a = _read_png(path)
    except ValueError as exc:
        if str(exc).startswith(repr(str(path))):  # ours: it names the file already
            raise
        msg = _one_line(exc)
        if "pickled" in msg:  # numpy's reading of a file that is not .npy/.npz data
            msg = "not NumPy array data (pickled objects are refused)"
        raise ValueError(f"cannot read {str(path)!r} as {suffix[1:].upper()}: {msg}") from None
    except (OSError, EOFError, zipfile.BadZipFile, RuntimeError, KeyError) as exc:
        raise ValueError(f"cannot read {str(path)!r} as {suffix[1:].upper()}: {_one_line(exc)}") from None
    except Exception as exc:  # image libraries raise many kinds on a corrupt file
        raise ValueError(f"cannot read {str(path)!r} as {suffix[1:].upper()}: {_one_line(exc)}") from None
    if key is not None and suffix not in (".npz", ".exr"):
        raise ValueError(f"{str(path)!r}: a key ({key!r}) applies only to .npz and .exr files")
    return np.asarray(a)


def _flip_rows(a: np.ndarray, path: Path, flip_y: bool) -> np.ndarray:
    """``a`` turned upside down when ``flip_y`` (the rows of an image or of a layer stack)."""
    suffix = _suffix(path)
    if flip_y:
        if a.ndim < 2:
            raise ValueError(
                f"{str(path)!r}: flip_y needs an image (H, W) or (H, W, C), got a flat array of "
                f"shape {a.shape}: save it as (height, width) first (np.reshape of the readback)"
            )
        if suffix == ".pfm":
            warnings.warn(
                f"{str(path)!r}: PFM stores the bottom row first by its format and is read top row "
                "first, so flip_y turns it upside down again; a glReadPixels buffer written "
                "straight to PFM needs no flip (drop flip_y / --flip-y)",
                FlipWarning,
                stacklevel=3,
            )
        # rows are axis 0 of an image (H, W) or (H, W, C); axis 1 of a stack (L, H, W[, C])
        image = a.ndim == 2 or (a.ndim == 3 and a.shape[-1] in (1, 2, 3, 4))
        a = np.ascontiguousarray(a[::-1] if image else np.flip(a, axis=1))
    return a


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def _to_float(a: np.ndarray, path: Path) -> np.ndarray:
    if a.dtype.kind == "u":
        return (a.astype(np.float64) / float(np.iinfo(a.dtype).max)).astype(np.float32)
    if a.dtype.kind == "b":
        return a.astype(np.float32)
    if a.dtype.kind == "i":
        return a.astype(np.float32)
    if a.dtype.kind == "f":
        return a if a.dtype in (np.float32, np.float64) else a.astype(np.float32)
    raise ValueError(f"{str(path)!r}: holds {a.dtype} data, not numbers")


def _pick(names, key, role, path, what):
    names = list(names)
    if key is not None:
        if key not in names:
            raise ValueError(f"{str(path)!r} has no {what} {key!r}; it has: {', '.join(names)}")
        return key
    if len(names) == 1:
        return names[0]
    for k in _DEFAULT_KEYS.get(role, ()):
        if k in names:
            return k
    raise ValueError(
        f"{str(path)!r} holds {len(names)} {what}s ({', '.join(names)}); name one with a key"
    )


def _read_npz(path: Path, key, role) -> np.ndarray:
    with np.load(path, allow_pickle=False) as npz:
        k = _pick(npz.files, key, role, path, "array")
        a = npz[k]
    if role in ("depth", "ao") and a.ndim == 3 and a.shape[0] >= 1 and a.shape[-1] not in (3, 4):
        a = a[0]  # a layer stack (L, H, W), as result.npz holds: layer 0
    elif role == "normals" and a.ndim == 4:
        a = a[0]
    return a


def _read_exr(path: Path, key, role) -> np.ndarray:
    import OpenEXR

    with open(path, "rb") as f:
        if f.read(4) != _EXR_MAGIC:
            raise ValueError(f"{str(path)!r} is not an OpenEXR file (bad magic number)")
    with OpenEXR.File(str(path), separate_channels=True) as exr:
        channels = {name: ch.pixels for name, ch in exr.channels().items()}
    # a "layer" is the channels named LAYER.X/Y/Z (or .R/G/B)
    layers = {}
    for name in channels:
        if "." in name:
            layers.setdefault(name.rsplit(".", 1)[0], []).append(name)
    vector = {}
    for layer in layers:
        for comps in (("X", "Y", "Z"), ("R", "G", "B")):
            full = [f"{layer}.{c}" for c in comps]
            if all(n in channels for n in full):
                vector[layer] = full
                break
    if {"R", "G", "B"} <= set(channels):
        vector["RGB"] = ["R", "G", "B"]
    candidates = list(channels) + [v for v in vector if v not in channels]
    if role == "normals" and key is None:
        vec_only = [v for v in vector if v not in channels]
        if len(vec_only) == 1:
            key = vec_only[0]
    k = _pick(candidates, key, role, path, "channel")
    if k in channels:
        return channels[k]
    return np.stack([channels[n] for n in vector[k]], axis=-1)


def _read_pfm(path: Path) -> np.ndarray:
    data = path.read_bytes()
    # header: "PF" or "Pf", then width height, then the scale (negative: little endian),
    # separated by whitespace; a single whitespace byte ends the header
    fields, pos = [], 0
    while len(fields) < 4:
        while pos < len(data) and data[pos:pos + 1].isspace():
            pos += 1
        start = pos
        while pos < len(data) and not data[pos:pos + 1].isspace():
            pos += 1
        if start == pos:
            raise ValueError(f"{str(path)!r} is not a PFM file (truncated header)")
        fields.append(data[start:pos])
    pos += 1
    magic = fields[0]
    if magic not in (b"PF", b"Pf"):
        raise ValueError(f"{str(path)!r} is not a PFM file (magic {magic[:8]!r})")
    try:
        w, h, scale = int(fields[1]), int(fields[2]), float(fields[3])
    except ValueError:
        raise ValueError(f"{str(path)!r}: bad PFM header {b' '.join(fields)[:60]!r}") from None
    if w < 1 or h < 1 or scale == 0:
        raise ValueError(f"{str(path)!r}: bad PFM size {w}x{h} or scale {scale}")
    c = 3 if magic == b"PF" else 1
    dtype = np.dtype("<f4") if scale < 0 else np.dtype(">f4")
    need = w * h * c * 4
    if len(data) - pos < need:
        raise ValueError(f"{str(path)!r}: PFM data is truncated ({len(data) - pos} of {need} bytes)")
    a = np.frombuffer(data, dtype=dtype, count=w * h * c, offset=pos).astype(np.float32)
    a = a.reshape((h, w, c) if c == 3 else (h, w))
    return a[::-1]  # PFM stores the bottom row first


def read_depth(path, *, key: str | None = None, flip_y: bool = False) -> np.ndarray:
    """A depth buffer ``(H, W)`` (:func:`read_image`; layer 0 of a stack; one channel of RGB).

    Parameters
    ----------
    path : str or Path
        The file; its suffix picks the format (:data:`IMAGE_SUFFIXES`).
    key : str, optional
        The ``.npz`` array or ``.exr`` channel; default the only one, else the first of
        ``depth``, ``Z``, ``Y``, ``R`` present.
    flip_y : bool
        Turn the image upside down (for OpenGL's bottom-left origin).

    Returns
    -------
    (H, W) ndarray
        The depth as stored (float32 unless float64; UNORM integers scaled to ``[0, 1]``).

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "z.npy"); np.save(p, np.ones((2, 3)))
    >>> read_depth(p).shape
    (2, 3)
    """
    d = read_depth_stored(path, key=key, flip_y=flip_y).depth
    return d.astype(np.float32) if d.dtype == np.float16 else d


class StoredDepth(NamedTuple):
    """A depth buffer and how its file stored it (:func:`read_depth_stored`).

    Parameters
    ----------
    depth : (H, W) ndarray
        The depth: float16, float32 or float64 as stored; UNORM integers scaled to ``[0, 1]``
        in float32.
    dtype : numpy.dtype
        The file's own dtype (``float16`` for a half-float EXR or ``.npy``, ``uint16`` for a
        16-bit PNG, ...).
    unorm_bits : int or None
        For an unsigned integer file (UNORM), its bits (8, 16, 32); None for floats.
    """

    #: The depth, float16/32/64 as stored, or UNORM scaled to [0, 1] in float32.
    depth: np.ndarray
    #: The file's own dtype.
    dtype: np.dtype
    #: Bits of an unsigned integer (UNORM) file, else None.
    unorm_bits: int | None


def read_depth_stored(path, *, key: str | None = None, flip_y: bool = False) -> StoredDepth:
    """A depth buffer as :func:`read_depth` reads it, with what its file stored.

    What the storage was sets how precise the values are, which the reference needs to find
    each pixel's surface on a mesh (:func:`ssao_ref.raster.depth.depth_error_bound`): a
    half-float buffer keeps its float16 values (read as float32 they would claim float32's
    precision), and a 16-bit integer file is a D16 buffer (``depth_bits=16``).

    Parameters
    ----------
    path, key, flip_y
        As :func:`read_depth`.

    Returns
    -------
    StoredDepth
        The depth (float16 kept), the file's dtype and its UNORM bits.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "z.npy"); np.save(p, np.ones((2, 3), np.float16))
    >>> s = read_depth_stored(p)
    >>> s.depth.dtype, s.dtype, s.unorm_bits
    (dtype('float16'), dtype('float16'), None)
    """
    path = Path(path)
    raw = _read_raw(path, key, "depth")
    a = raw if raw.dtype == np.float16 else _to_float(raw, path)
    a = _flip_rows(a, path, flip_y)
    if a.ndim == 3 and a.shape[-1] not in (1, 2, 3, 4):
        a = a[0]  # a layer stack (L, H, W) in a .npy: layer 0
    bits = raw.dtype.itemsize * 8 if raw.dtype.kind == "u" else None
    return StoredDepth(_single_channel(a, path, "depth"), raw.dtype, bits)


def read_ao(path, *, key: str | None = None, flip_y: bool = False) -> np.ndarray:
    """An AO image ``(H, W)``; RGB(A) whose colour channels are equal gives one of them.

    Parameters
    ----------
    path : str or Path
        The file; its suffix picks the format (:data:`IMAGE_SUFFIXES`).
    key : str, optional
        The ``.npz`` array or ``.exr`` channel; default the only one, else the first of
        ``occlusion``, ``visibility``, ``ao``, ``AO``, ``Y``, ``R`` present.
    flip_y : bool
        Turn the image upside down (for OpenGL's bottom-left origin).

    Returns
    -------
    (H, W) ndarray
        The values as stored (visibility or occlusion; float32 unless float64, UNORM
        integers scaled to ``[0, 1]``).

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "ao.pfm"); write_image(p, np.full((2, 3), 0.5))
    >>> read_ao(p).tolist()
    [[0.5, 0.5, 0.5], [0.5, 0.5, 0.5]]
    """
    a = read_image(path, key=key, flip_y=flip_y, role="ao")
    return _single_channel(a, path, "AO")


def _single_channel(a: np.ndarray, path, what: str) -> np.ndarray:
    if a.ndim == 3 and a.shape[-1] in (1, 2, 3, 4):
        if a.shape[-1] in (2, 4):
            a = a[..., : a.shape[-1] - 1]  # drop alpha
        if a.shape[-1] > 1 and not all(np.array_equal(a[..., 0], a[..., i], equal_nan=True) for i in range(1, a.shape[-1])):
            raise ValueError(
                f"{str(path)!r}: the {what} image has {a.shape[-1]} colour channels that differ; "
                "give a single-channel image (or an .exr/.npz key)"
            )
        a = a[..., 0]
    if a.ndim != 2:
        raise ValueError(f"{str(path)!r}: a {what} image must be (H, W), got shape {a.shape}")
    return a


def read_normals(path, *, key: str | None = None, flip_y: bool = False) -> np.ndarray:
    """Eye-space normals ``(H, W, 3)``; UNORM (integer) images are decoded with ``2 u - 1``.

    A normal buffer read back from OpenGL with ``flip_y`` keeps its vectors: only the rows move
    (the eye-space +Y axis is up in either origin). Normals are not renormalised here.

    Parameters
    ----------
    path : str or Path
        The file; its suffix picks the format (:data:`IMAGE_SUFFIXES`).
    key : str, optional
        The ``.npz`` array or ``.exr`` layer; default the only one, else the first of
        ``normal`` (``normal.X/Y/Z``), ``N``, ``RGB`` present.
    flip_y : bool
        Turn the rows upside down (for OpenGL's bottom-left origin).

    Returns
    -------
    (H, W, 3) ndarray
        The eye-space normals.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "n.png")
    >>> write_image(p, np.array([[[0.0, 0.0, 1.0]]]) * 0.5 + 0.5, bits=16)
    >>> read_normals(p).round(4).tolist()
    [[[0.0, 0.0, 1.0]]]
    """
    p = Path(path)
    raw = read_image(p, key=key, flip_y=flip_y, role="normals")
    unorm = p.suffix.lower() in (".png", ".tif", ".tiff") and _is_integer_file(p)
    if raw.ndim == 4 and raw.shape[-1] == 3:
        raw = raw[0]
    if raw.ndim != 3 or raw.shape[-1] not in (3, 4):
        raise ValueError(f"{str(p)!r}: normals must be (H, W, 3), got shape {raw.shape}")
    n = raw[..., :3]
    if unorm:
        n = n * 2.0 - 1.0
    return n


def _is_integer_file(path: Path) -> bool:
    if path.suffix.lower() == ".png":
        return True  # PNG holds unsigned integers only
    import tifffile

    with tifffile.TiffFile(path) as tif:
        return tif.pages[0].dtype.kind in "ui"


# ------------------------------------------------------------------------------ PNG
# Pillow (behind imageio) reads 16-bit colour PNGs as 8-bit and cannot write them, so 16-bit
# colour PNGs are decoded here, and every PNG is encoded here (filter 0, zlib): a few lines of
# the PNG specification (ISO/IEC 15948), exact for 8 and 16 bits.
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_CHANNELS = {0: 1, 2: 3, 4: 2, 6: 4}  # colour type -> samples per pixel (3, palette: Pillow)


def _png_chunks(data: bytes):
    pos = len(_PNG_SIGNATURE)
    while pos + 8 <= len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        yield kind, data[pos + 8:pos + 8 + length]
        pos += 12 + length


def _read_png(path: Path) -> np.ndarray:
    data = path.read_bytes()
    if not data.startswith(_PNG_SIGNATURE):
        raise ValueError(f"{str(path)!r} is not a PNG file (bad signature)")
    chunks = list(_png_chunks(data))
    if not chunks or chunks[0][0] != b"IHDR" or len(chunks[0][1]) != 13:
        raise ValueError(f"{str(path)!r}: PNG without a valid IHDR chunk")
    w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", chunks[0][1])
    if depth != 16 or ctype not in (2, 4, 6):
        import imageio.v3 as iio  # 8-bit anything and 16-bit grey: Pillow reads them exactly

        return iio.imread(path, extension=".png")
    if interlace:
        raise ValueError(f"{str(path)!r}: interlaced 16-bit colour PNGs are not supported")
    c = _PNG_CHANNELS[ctype]
    bpp = 2 * c
    raw = np.frombuffer(zlib.decompress(b"".join(d for k, d in chunks if k == b"IDAT")), np.uint8)
    stride = w * bpp
    if raw.size != h * (stride + 1):
        raise ValueError(f"{str(path)!r}: PNG image data has {raw.size} bytes, expected {h * (stride + 1)}")
    rows = raw.reshape(h, stride + 1)
    filt = rows[:, 0].astype(np.int64)
    if (filt > 4).any():
        y = int(np.argmax(filt > 4))
        raise ValueError(f"{str(path)!r}: bad PNG filter type {int(filt[y])} in row {y}")
    data = rows[:, 1:].reshape(h, w, bpp).astype(np.int64)
    # Every filter predicts a pixel from its left, upper and upper-left neighbours only, so the
    # pixels of one anti-diagonal (x + y = d) are independent: H + W - 1 vectorised steps.
    out = np.zeros((h + 1, w + 1, bpp), np.int64)  # a zero row and column before the image
    for d in range(h + w - 1):
        y = np.arange(max(0, d - w + 1), min(h, d + 1))
        x = d - y
        left, up, upleft = out[y + 1, x], out[y, x + 1], out[y, x]
        f = filt[y][:, None]
        paeth_p = left + up - upleft
        pa, pb, pc = np.abs(paeth_p - left), np.abs(paeth_p - up), np.abs(paeth_p - upleft)
        paeth = np.where((pa <= pb) & (pa <= pc), left, np.where(pb <= pc, up, upleft))
        pred = np.select([f == 1, f == 2, f == 3, f == 4], [left, up, (left + up) >> 1, paeth], 0)
        out[y + 1, x + 1] = (data[y, x] + pred) & 255
    out = out[1:, 1:]
    b = out.astype(np.uint8).reshape(h, w, c, 2)
    return (b[..., 0].astype(np.uint16) << 8) | b[..., 1]


def _png_bytes(a: np.ndarray) -> bytes:
    """PNG of a uint8/uint16 ``(H, W)`` or ``(H, W, 1..4)`` array (filter 0, zlib level 6)."""
    if a.ndim == 2:
        a = a[..., None]
    h, w, c = a.shape
    depth = 16 if a.dtype == np.uint16 else 8
    ctype = {1: 0, 2: 4, 3: 2, 4: 6}[c]
    rows = np.ascontiguousarray(a.astype(">u2" if depth == 16 else np.uint8)).view(np.uint8).reshape(h, -1)
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rows], axis=1).tobytes()

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", w, h, depth, ctype, 0, 0, 0)
    return _PNG_SIGNATURE + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")


# ------------------------------------------------------------------------------ writers
def _temp_path(path: Path) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
    os.close(fd)
    return Path(tmp)


def _replace_atomic(tmp: Path, path: Path) -> None:
    with open(tmp, "rb+") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_exr(path, channels: dict, *, half: bool = False) -> None:
    """Write ``(H, W)`` float arrays as the channels of one OpenEXR file (ZIP compression).

    Parameters
    ----------
    path : str or Path
        The ``.exr`` file (written under a temporary name, then renamed).
    channels : dict of str to (H, W) or (H, W, 3) array
        Channel name -> image; an ``(H, W, 3)`` array becomes ``NAME.X``, ``NAME.Y``,
        ``NAME.Z``. Stored as float32 (``half=True``: float16); ``inf`` and NaN are kept.
    half : bool
        Store float16 (half) channels instead of float32.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "r.exr")
    >>> write_exr(p, {"depth": np.array([[1.0, np.inf]]), "normal": np.zeros((1, 2, 3))})
    >>> read_image(p, key="depth").tolist(), read_image(p, key="normal").shape
    ([[1.0, inf]], (1, 2, 3))
    """
    import OpenEXR

    path = Path(path)
    if not channels:
        raise ValueError("write_exr needs at least one channel")
    dtype = np.float16 if half else np.float32
    flat: dict[str, np.ndarray] = {}
    shape = None
    for name, image in channels.items():
        a = np.asarray(image)
        if a.dtype.kind not in "biuf":
            raise ValueError(f"channel {name!r} must be numeric, got dtype {a.dtype}")
        parts = {name: a} if a.ndim == 2 else (
            {f"{name}.{c}": a[..., i] for i, c in enumerate("XYZ")} if a.ndim == 3 and a.shape[-1] == 3 else None
        )
        if parts is None:
            raise ValueError(f"channel {name!r} must be (H, W) or (H, W, 3), got shape {a.shape}")
        for n, img in parts.items():
            if shape is None:
                shape = img.shape
            if img.shape != shape:
                raise ValueError(f"channel {n!r} has shape {img.shape}, the others {shape}")
            flat[n] = np.ascontiguousarray(img, dtype=dtype)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    tmp = _temp_path(path)
    try:
        with OpenEXR.File(header, flat) as exr:
            exr.write(str(tmp))
        _replace_atomic(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_image(path, image, *, bits: int = 8, key: str = "image") -> None:
    """Write one image in the format its suffix names (:data:`IMAGE_SUFFIXES`).

    Parameters
    ----------
    path : str or Path
        The file written; its suffix picks the format (written under a temporary name, then
        renamed).
    image : (H, W) or (H, W, 3) array
        Float data for ``.npy``/``.npz``/``.exr``/``.pfm``/``.tiff`` (float32; float64 stays
        float64 in ``.npy``/``.npz``); for ``.png`` and for ``.tiff`` with ``bits`` 8 or 16,
        values in ``[0, 1]`` stored as UNORM (rounded; out-of-range values are refused).
    bits : {8, 16, 32}
        Integer depth of a ``.png`` (8 or 16) or ``.tiff`` (8, 16, or 32 for float32).
    key : str
        The array name in an ``.npz``, the channel name in an ``.exr``.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "d.tiff"); write_image(p, np.eye(2), bits=32)
    >>> read_image(p).tolist()
    [[1.0, 0.0], [0.0, 1.0]]
    """

    path = Path(path)
    suffix = _suffix(path)
    a = np.asarray(image)
    if a.dtype.kind not in "biuf":
        raise ValueError(f"image must be numeric, got dtype {a.dtype}")
    if not (a.ndim == 2 or (a.ndim == 3 and a.shape[-1] in (3, 4))) and suffix not in (".npy", ".npz"):
        raise ValueError(f"image must be (H, W) or (H, W, 3), got shape {a.shape}")
    if suffix == ".exr":
        write_exr(path, {key: a})
        return
    buf = io.BytesIO()
    if suffix == ".npy":
        np.save(buf, a)
    elif suffix == ".npz":
        np.savez_compressed(buf, **{key: a})
    elif suffix == ".pfm":
        f = np.ascontiguousarray(a[..., :3] if a.ndim == 3 else a, dtype="<f4")
        magic = b"PF" if f.ndim == 3 else b"Pf"
        buf.write(magic + b"\n%d %d\n-1.0\n" % (f.shape[1], f.shape[0]))
        buf.write(np.ascontiguousarray(f[::-1]).tobytes())
    elif suffix in (".tif", ".tiff"):
        import tifffile

        if bits == 32:
            data = a.astype(np.float32)
        else:
            data = _unorm(a, bits, path)
        tifffile.imwrite(buf, data)
    else:
        if bits not in (8, 16):
            raise ValueError(f"bits must be 8 or 16 for a PNG, got {bits}")
        buf.write(_png_bytes(_unorm(a, bits, path)))
    write_atomic(path, buf.getvalue())


def _unorm(a: np.ndarray, bits: int, path: Path) -> np.ndarray:
    if bits not in (8, 16):
        raise ValueError(f"bits must be 8, 16 or 32, got {bits}")
    f = a.astype(np.float64)
    if not np.isfinite(f).all() or f.min(initial=0.0) < 0 or f.max(initial=0.0) > 1:
        raise ValueError(f"{str(path)!r}: a {bits}-bit image needs values in [0, 1]")
    top = 2**bits - 1
    return np.round(f * top).astype(np.uint8 if bits == 8 else np.uint16)


# ------------------------------------------------------------------------------ cameras
#: Entries of a projection matrix that a centred, square-pixel pinhole has as 0, and the
#: tolerance on them (relative to the largest entry: a float32 matrix is good to ~1e-7).
_PROJ_ZERO = ((0, 1), (0, 2), (0, 3), (1, 0), (1, 2), (1, 3), (2, 0), (2, 1), (3, 0), (3, 1), (3, 3))
_PROJ_TOL = 1e-6
#: Relative tolerance on square pixels: ``P[1][1] / P[0][0]`` against ``width / height``.
_ASPECT_TOL = 1e-5
_CONVENTIONS = ("opengl", "direct3d")
_CAMERA_FILE_KEYS = ("width", "height", "fov_y_deg", "near", "far", "projection", "convention")


def load_table(path: Path, what: str) -> dict:
    """A TOML or JSON file (by its suffix) as a dict; ``what`` names it in error messages
    (ValueError: missing, unreadable, not valid TOML/JSON, not a table)."""
    import json
    import tomllib

    if not path.is_file():
        raise ValueError(f"{what} file not found: {str(path)!r}")
    try:
        text = path.read_text(encoding="utf-8")
        if path.suffix.lower() == ".json":
            data = json.loads(text)
        else:
            data = tomllib.loads(text)
    except (ValueError, OSError, UnicodeDecodeError) as exc:  # JSONDecodeError, TOMLDecodeError
        kind = "JSON" if path.suffix.lower() == ".json" else "TOML"
        raise ValueError(f"{what} file {str(path)!r} is not valid {kind}: {_one_line(exc)}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{what} file {str(path)!r} must hold a table, got {type(data).__name__}")
    return data


def _matrix4(value, where: str) -> np.ndarray:
    try:
        m = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{where} must be 4 rows of 4 numbers, got {value!r}") from None
    if m.shape != (4, 4) or not np.isfinite(m).all():
        raise ValueError(f"{where} must be 4 rows of 4 finite numbers, got {value!r}")
    return m


def camera_from_projection(projection, width: int, height: int, *, convention: str = "opengl") -> dict:
    """Field of view, near and far of a perspective projection matrix, checked against a Camera.

    Parameters
    ----------
    projection : (4, 4) array
        The matrix that maps eye-space column vectors to clip space, ``clip = P @ (x, y, z, 1)``
        (rows as written, ``P[row][column]``): right-handed (``P[3][2] = -1``, looking down
        -Z, as OpenGL's ``gluPerspective`` and ``XMMatrixPerspectiveFovRH``) or left-handed
        (``P[3][2] = +1``, looking down +Z; ``z`` is negated). A row-vector (transposed)
        matrix, as Direct3D code stores it, is refused with a hint.
    width, height : int
        The image size (for the square-pixel check).
    convention : {"opengl", "direct3d"}
        The clip-space depth range: OpenGL ``z_ndc`` in ``[-1, 1]``, Direct3D (and Vulkan,
        Metal) ``[0, 1]``. Far may be infinite (``P[2][2] = -1`` or ``-1`` after the
        ``z`` flip).

    Returns
    -------
    dict
        ``fov_y_deg``, ``near``, ``far``: the keyword arguments of :class:`ssao_ref.Camera`.

    Raises
    ------
    ValueError
        An off-centre (``P[0][2]``, ``P[1][2]`` not 0: a jittered or asymmetric frustum) or
        sheared matrix, non-square pixels (``P[1][1] / P[0][0]`` is not ``width / height``), an
        orthographic or reversed-Z matrix; the message names the entries.

    Notes
    -----
    With ``A = P[2][2]``, ``B = P[2][3]``: OpenGL maps ``z = -n`` to -1 and ``z = -f`` to +1,
    so ``n = B / (A - 1)``, ``f = B / (A + 1)``; Direct3D maps them to 0 and 1, so
    ``n = B / A``, ``f = B / (A + 1)``. ``fov_y = 2 atan(1 / P[1][1])``. Both conventions give
    the same window depth ``f (z - n) / ((f - n) z)`` for a linear depth ``z``, so a
    ``--kind window`` buffer reads the same either way once near and far are known.

    Examples
    --------
    >>> from ssao_ref import Camera
    >>> p = Camera(64, 48, fov_y_deg=60.0, near=0.1, far=50.0).ndc_from_eye
    >>> c = camera_from_projection(p, 64, 48)
    >>> round(c["fov_y_deg"], 9), round(c["near"], 9), round(c["far"], 9)
    (60.0, 0.1, 50.0)
    """
    from .._validation import check_choice

    check_choice(convention, "convention", _CONVENTIONS)
    p = _matrix4(projection, "projection")
    scale = float(np.max(np.abs(p)))
    if abs(abs(p[2, 3]) - 1) < _PROJ_TOL and abs(abs(p[3, 2]) - 1) > _PROJ_TOL:
        raise ValueError(
            f"projection looks transposed (row-vector layout): P[2][3] = {p[2, 3]:g} and "
            f"P[3][2] = {p[3, 2]:g}; "
            "give the matrix that maps column vectors, clip = P @ (x, y, z, 1)"
        )
    if abs(abs(p[3, 2]) - 1) > _PROJ_TOL:
        raise ValueError(
            f"projection must be a perspective matrix with P[3][2] = -1 (right-handed) or +1 "
            f"(left-handed), got P[3][2] = {p[3, 2]:g}"
        )
    if p[3, 2] > 0:  # left-handed: z_lh = -z_rh, so the z column changes sign
        p = p.copy()
        p[:, 2] *= -1.0
    bad = [(i, j) for i, j in _PROJ_ZERO if abs(p[i, j]) > _PROJ_TOL * scale]
    if bad:
        entries = ", ".join(f"P[{i}][{j}] = {p[i, j]:g}" for i, j in bad)
        raise ValueError(
            f"projection must be a centred pinhole with square pixels (ssao_ref.Camera); "
            f"these entries should be 0: {entries} (an off-centre, jittered or sheared frustum)"
        )
    sx, sy = p[0, 0], p[1, 1]
    if not (sx > 0 and sy > 0):
        raise ValueError(
            f"projection must have P[0][0] > 0 and P[1][1] > 0 (no mirrored axis), got "
            f"P[0][0] = {sx:g}, P[1][1] = {sy:g}"
        )
    aspect = sy / sx
    if abs(aspect / (width / height) - 1) > _ASPECT_TOL:
        raise ValueError(
            f"projection has P[1][1] / P[0][0] = {aspect:.6g}, but a {width}x{height} image with "
            f"square pixels needs width / height = {width / height:.6g}"
        )
    a, b = p[2, 2], p[2, 3]
    with np.errstate(divide="ignore"):
        if convention == "opengl":
            near = b / (a - 1.0)
        else:
            near = b / a if a != 0 else np.nan
        far = np.inf if abs(a + 1.0) <= _PROJ_TOL else b / (a + 1.0)
    if not (np.isfinite(near) and near > 0 and far > near):
        raise ValueError(
            f"projection P[2][2] = {a:g}, P[2][3] = {b:g} give near = {near:g}, far = {far:g} in "
            f"the {convention} convention, not 0 < near < far (a reversed-Z matrix, or the other "
            "convention? give near and far instead)"
        )
    fov = float(np.degrees(2.0 * np.arctan(1.0 / sy)))
    return {"fov_y_deg": fov, "near": float(near), "far": float(far)}


def read_camera(path, *, view=None):
    """A :class:`ssao_ref.Camera` from a TOML or JSON camera file (and a view file).

    Parameters
    ----------
    path : str or Path
        ``.json`` is read as JSON, anything else as TOML. Keys (top level, or in a ``camera``
        table): ``width``, ``height`` (required), and either ``fov_y_deg``, ``near``, ``far``
        (as in scene files: 60 degrees, 0.1, 100 by default) or ``projection``, 4 rows of 4
        numbers (see :func:`camera_from_projection`) with ``convention = "opengl"`` (default)
        or ``"direct3d"``. ``[effects.NAME]`` tables may sit beside them (read by
        ``ssao-ref reference``, ignored here).
    view : str or Path, optional
        A TOML/JSON file with ``world_from_eye`` (4 rows of 4: the camera's pose, mapping
        eye-space column vectors to world space; a rotation and a translation) or ``eye``,
        ``target``, ``up``. Without it the camera sits at the origin looking down -Z (eye
        space is world space).

    Returns
    -------
    Camera
        The camera, with its pose from ``view``.

    Examples
    --------
    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "cam.toml")
    >>> _ = open(p, "w").write("width = 64\\nheight = 48\\nfov_y_deg = 45.0\\n")
    >>> cam = read_camera(p); cam.shape, cam.fov_y_deg, cam.near
    ((48, 64), 45.0, 0.1)
    """
    from .._validation import check_int, check_real
    from ..scene.camera import Camera

    path = Path(path)
    data = load_table(path, "camera")
    if isinstance(data.get("camera"), dict):  # laid out like a scene file: [camera], [effects.*]
        for key in data:
            if key not in ("camera", "effects"):
                raise ValueError(f"{key}: unknown key beside [camera] in {str(path)!r}; known: camera, effects")
        data = data["camera"]
    else:
        data = {k: v for k, v in data.items() if k != "effects"}
    for key in data:
        if key not in _CAMERA_FILE_KEYS:
            raise ValueError(f"camera.{key}: unknown key; known keys: {', '.join(_CAMERA_FILE_KEYS)}")
    for key in ("width", "height"):
        if key not in data:
            raise ValueError(f"camera.{key} is missing in {str(path)!r} (the depth buffer's size)")
    width = check_int(data["width"], "camera.width", minimum=1)
    height = check_int(data["height"], "camera.height", minimum=1)
    kwargs = {}
    if "projection" in data:
        clash = [k for k in ("fov_y_deg", "near", "far") if k in data]
        if clash:
            raise ValueError(f"camera: give either projection or {', '.join(clash)}, not both")
        convention = data.get("convention", "opengl")
        if convention not in _CONVENTIONS:
            raise ValueError(f"camera.convention must be one of 'opengl', 'direct3d'; got {convention!r}")
        try:
            kwargs = camera_from_projection(data["projection"], width, height, convention=convention)
        except ValueError as exc:
            raise ValueError(f"camera.{exc}") from None
    else:
        if "convention" in data:
            raise ValueError("camera.convention applies only with camera.projection")
        for key in ("fov_y_deg", "near", "far"):
            if key in data:
                kwargs[key] = check_real(data[key], f"camera.{key}", allow_inf=key == "far")
    if view is not None:
        kwargs.update(_read_view(Path(view)))
    try:
        return Camera(width, height, **kwargs)
    except ValueError as exc:
        raise ValueError(f"camera: {exc}") from None


def _read_view(path: Path) -> dict:
    from .._validation import check_vector3

    data = load_table(path, "view")
    keys = set(data)
    if keys == {"world_from_eye"}:
        m = _matrix4(data["world_from_eye"], "view.world_from_eye")
        r = m[:3, :3]
        if not (np.allclose(r.T @ r, np.eye(3), atol=1e-5) and np.linalg.det(r) > 0) or not np.allclose(m[3], [0, 0, 0, 1]):
            raise ValueError(
                "view.world_from_eye must be a rotation and a translation (orthonormal, "
                "det +1, last row 0 0 0 1): scale, shear or a mirror would change depths"
            )
        eye = m[:3, 3]
        return {"eye": tuple(eye), "target": tuple(eye - r[:, 2]), "up": tuple(r[:, 1])}
    if keys <= {"eye", "target", "up"} and {"eye", "target"} <= keys:
        return {k: check_vector3(v, f"view.{k}") for k, v in data.items()}
    raise ValueError(
        f"view file {str(path)!r} must hold world_from_eye (4x4) or eye, target[, up]; "
        f"got keys {', '.join(sorted(keys)) or '(none)'}"
    )
