"""Named work arrays that a chunked kernel reuses from chunk to chunk.

The fast kernels (:func:`ssao_ref.methods.hbao.hbao`, :func:`ssao_ref.methods.gtao.gtao`)
process an image in chunks of at most ``n_max`` pixels and keep each intermediate quantity in
a ``(rows, n)`` array. Allocating those arrays afresh for every chunk costs page faults; a
:class:`Workspace` allocates each name once per call, for the largest chunk, and hands out
contiguous views of it. It holds scratch memory only: what a kernel computes does not depend
on it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Workspace"]


class Workspace:
    """Work arrays by name, allocated once for chunks of up to ``n_max`` pixels.

    Parameters
    ----------
    n_max : int
        The largest chunk, in pixels (columns of an array).
    dtype : numpy dtype
        The default dtype of the arrays (the kernel's working dtype).
    min_rows : int
        Rows allocated at least for a name, so that a name asked for again with more rows
        (up to ``min_rows``) reuses its buffer.

    Examples
    --------
    >>> import numpy as np
    >>> ws = Workspace(8, np.float32)
    >>> a = ws.array("e", 2, 5)
    >>> a.shape, a.dtype.name, a.flags.c_contiguous
    ((2, 5), 'float32', True)
    >>> bool(np.shares_memory(ws.array("e", 1, 8), a))  # the same buffer, handed out again
    True
    """

    def __init__(self, n_max: int, dtype, *, min_rows: int = 1):
        self.n_max, self.dtype, self.min_rows = n_max, np.dtype(dtype), min_rows
        self._buffers: dict[str, np.ndarray] = {}

    def allocated(self, name: str) -> int:
        """Elements allocated for ``name`` so far (0 before its first :meth:`array`): what a
        kernel that sizes a buffer by its own rule can reuse in its next chunk.

        Parameters
        ----------
        name : str
            The buffer.

        Returns
        -------
        int
            Its size in elements.
        """
        buf = self._buffers.get(name)
        return 0 if buf is None else buf.size

    def array(self, name: str, rows: int, n: int, dtype=None) -> np.ndarray:
        """A contiguous ``(rows, n)`` view of the buffer ``name`` (uninitialised contents).

        Parameters
        ----------
        name : str
            The buffer; views of one name share memory, those of different names do not.
        rows, n : int
            The shape; ``rows * n`` may be at most ``max(rows, min_rows) * n_max`` for the
            buffer to be reused (a larger request reallocates it).
        dtype : numpy dtype, optional
            The array's dtype (default: the workspace's); a buffer of another dtype is
            reallocated.

        Returns
        -------
        (rows, n) ndarray
            A view of the buffer: its contents are what the last user of the name left.
        """
        dtype = self.dtype if dtype is None else np.dtype(dtype)
        buf = self._buffers.get(name)
        if buf is None or buf.size < rows * n or buf.dtype != dtype:
            size = max(rows, self.min_rows) * max(self.n_max, n)
            buf = self._buffers[name] = np.empty(size, dtype)
        return buf[:rows * n].reshape(rows, n)
