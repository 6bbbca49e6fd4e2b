"""Read-only arrays for users, their writeable owners for the Numba kernels.

A scene's arrays (model, meshes) are read-only, so that a script cannot change a scene
under a running solver. Numba's Python-level ``typeof`` of a read-only array takes 8-10
µs (a writeable one is typed in C), and a solver step passes some twenty of them: a
896-sphere settling step took 153-225 µs with read-only arrays against 149-153 µs with
writeable ones (alternated runs, ``benchmarks/RESULTS.md``). So each read-only array is
a view of a private writeable owner (:func:`readonly_view`), and the drivers pass the
owner (:class:`KernelView`). The kernels never write these arrays.
"""

from __future__ import annotations

import numpy as np


def readonly_view(array, dtype=None) -> np.ndarray:
    """A read-only, C-contiguous view of a private writeable copy of ``array``."""
    owner = np.array(array, dtype=dtype, order="C", copy=True)
    view = owner.view()
    view.flags.writeable = False
    return view


def kernel_array(array: np.ndarray) -> np.ndarray:
    """The writeable owner of a :func:`readonly_view`; any other array unchanged."""
    base = array.base
    if (not array.flags.writeable and isinstance(base, np.ndarray) and base.flags.writeable
            and base.shape == array.shape and base.dtype == array.dtype
            and base.flags.c_contiguous):
        return base
    return array


class KernelView:
    """Attribute access to a frozen object with its read-only arrays swapped for their
    writeable owners (see the module docstring); other attributes pass through.

    Values are looked up once and kept: the object must not change (a ``DemModel``, a
    ``TriangleMesh``).
    """

    def __init__(self, obj) -> None:
        self._obj = obj

    def __getattr__(self, name: str):
        if name.startswith("__") or name == "_obj":  # copy and pickle probe these
            raise AttributeError(name)
        value = getattr(self._obj, name)
        if isinstance(value, np.ndarray):
            value = kernel_array(value)
        self.__dict__[name] = value
        return value

    def __deepcopy__(self, memo) -> KernelView:
        return self  # it views an immutable object

    def __reduce__(self):
        return KernelView, (self._obj,)
