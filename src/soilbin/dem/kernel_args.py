"""Read-only arrays for users, their writeable owners for the Numba kernels.

A scene's arrays (model, meshes) are read-only, so that a script cannot change a scene
under a running solver. Numba, however, types a read-only argument through a slow Python
path at every call (about 8 µs per argument, against well under 1 µs for a writeable
one): on a 900-sphere settling scene that was 118 of the 272 µs of a time step, and the
mesh contact call of the slip test took 160 µs where its work takes 27 µs. So each
read-only array is a view of a private writeable owner (:func:`readonly_view`), and the
drivers pass the owner (:class:`KernelView`). The kernels never write these arrays.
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
