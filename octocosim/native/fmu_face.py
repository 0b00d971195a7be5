"""The C side's view of an FMU instance: the ``seg_fmu`` struct of ``native/c/fmu_calls.h``, in ctypes.

The compiled segment loop and the compiled model-exchange integrator call an
FMU's own FMI functions; :func:`fmu_face` hands them the instance's handle,
function addresses, value references and buffers.
"""

from __future__ import annotations

import ctypes

import numpy as np

__all__ = ["FmuFace", "fmu_face", "indices"]

_LL, _D, _P = ctypes.c_longlong, ctypes.c_double, ctypes.c_void_p

_FIELDS = [("comp", _P), ("set_real", _P), ("get_real", _P), ("do_step", _P), ("fmi", _LL), ("n_in", _LL),
               ("n_out", _LL), ("check_inputs", _LL), ("in_vr", _P), ("out_vr", _P), ("inp", _P), ("out", _P),
               ("t", _D)]


class FmuFace(ctypes.Structure):
    """Mirror of ``seg_fmu`` (every field 8 bytes, so no padding)."""

    _fields_ = _FIELDS


def indices(index, length: int) -> np.ndarray:
    """A slice or an index array as int64 indices.

    Parameters
    ----------
    index : slice or array of int
        Positions in a vector.
    length : int
        The vector's length (for a slice).

    Examples
    --------
    >>> indices(slice(2, 5), 10).tolist(), indices([4, 1], 10).tolist()
    ([2, 3, 4], [4, 1])
    """
    if isinstance(index, slice):
        return np.arange(*index.indices(length), dtype=np.int64)
    return np.ascontiguousarray(index, dtype=np.int64)


def fmu_face(inst) -> "FmuFace":
    """The C view of the :class:`~octocosim.fmu.instance.FMUInstance` `inst` (pointing into its buffers).

    Parameters
    ----------
    inst : octocosim.fmu.instance.FMUInstance
        An instantiated co-simulation or model-exchange FMU.
    """
    calls, dll = inst.calls, inst.calls.dll
    names = ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep") if inst.fmi == 2 else \
        ("fmi3SetFloat64", "fmi3GetFloat64", "fmi3DoStep")
    addr = [ctypes.cast(getattr(dll, n), _P).value for n in names]
    return FmuFace(calls.c.value if hasattr(calls.c, "value") else calls.c, *addr, inst.fmi, len(inst.inputs),
                len(inst.outputs), int(inst.check_inputs), ctypes.addressof(inst._in_vr),
                ctypes.addressof(inst._out_vr), inst.inputs.ctypes.data, inst.outputs.ctypes.data, inst.t)


