"""Many arrays laid out in two buffers, so that a compiled call takes two arguments instead of dozens.

numba unboxes every array argument of a call from Python (about 0.25 µs each on the reference VM): the proximity
call took 36 of them, 9 µs per iteration before its kernel ran. ``Packed`` copies float64 and integer arrays of
one to three dimensions into one float64 and one int64 buffer and hands back a view of each in the buffers; the
kernel side (``_proximity_kernel.unpack``) takes the views back by position.

The views replace the originals wherever they were held (``Packed.rebind``), so every reader, compiled or numpy,
and every in-place write goes through the one copy: a copy beside the originals could go stale, and a kernel
would then plan through an obstacle that has moved. (Arrays of an immutable holder, such as the frozen
``ChainKinematics``, stay where they are: nothing writes them, so their copy in the buffer cannot drift.)
"""

from __future__ import annotations

import numpy as np

HEADER = 5  # int64 slots per entry at the head of the int buffer: (offset, ndim, d0, d1, d2)


class Packed:
    """The arrays ``arrays`` (float64 or integer, C order, 1-3 dimensions) in two buffers: ``F`` (float64) and
    ``I`` (int64: one ``HEADER`` row per entry, then the integer data, as int64). ``views[k]`` is entry k in its
    buffer."""

    def __init__(self, arrays: tuple[np.ndarray, ...]) -> None:
        self.signature = tuple(_code(a, k) for k, a in enumerate(arrays))
        n = len(arrays)
        n_float = sum(a.size for a in arrays if a.dtype == np.float64)
        n_int = sum(a.size for a in arrays if a.dtype != np.float64)
        self.F = np.empty(n_float)
        self.I = np.zeros(HEADER * n + n_int, np.int64)
        views = []
        f_at, i_at = 0, HEADER * n
        for k, a in enumerate(arrays):
            shape = a.shape + (1,) * (3 - a.ndim)
            if a.dtype == np.float64:
                buf, at = self.F, f_at
                f_at += a.size
            else:
                buf, at = self.I, i_at
                i_at += a.size
            self.I[HEADER * k: HEADER * (k + 1)] = (at, a.ndim) + shape
            view = buf[at: at + a.size].reshape(a.shape)
            view[...] = a
            views.append(view)
        self.views = tuple(views)
        self._originals = arrays  # kept alive, so that their ids name them
        self._index = {id(a): k for k, a in enumerate(arrays)}

    def view_of(self, value: object) -> object:
        """The view of ``value`` if it is one of the packed arrays, else ``value`` itself."""
        k = self._index.get(id(value))
        return self.views[k] if k is not None and value is self._originals[k] else value

    def rebind(self, *holders: object) -> None:
        """Replace every attribute of ``holders`` that is one of the packed arrays by its view."""
        for h in holders:
            for name, value in list(vars(h).items()):
                view = self.view_of(value)
                if view is not value:
                    setattr(h, name, view)

    def swap(self, arrays: tuple) -> tuple:
        """``arrays`` with every packed array replaced by its view (anything else kept as it is)."""
        return tuple(self.view_of(a) for a in arrays)


def _code(a: np.ndarray, k: int) -> str:
    if (not isinstance(a, np.ndarray) or not (a.dtype == np.float64 or a.dtype.kind == "i")
            or not 1 <= a.ndim <= 3):
        raise TypeError(f"packed entry {k}: a float64 or integer array of 1-3 dimensions is needed, got "
                        f"{type(a).__name__} {getattr(a, 'dtype', '')} {getattr(a, 'shape', '')}")
    if not a.flags.c_contiguous:
        raise TypeError(f"packed entry {k}: a C-contiguous array is needed")
    return ("f" if a.dtype == np.float64 else "i") + str(a.ndim)  # an integer array is held as int64
