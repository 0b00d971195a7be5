"""Fast numeric calls of CasADi functions through generated, compiled C.

Calling a :class:`casadi.Function` from Python costs tens of microseconds,
far more than evaluating a small rigid-body model.  :func:`compile_functions`
generates C for a set of functions with :class:`casadi.CodeGenerator`,
compiles it into a shared library (cached on disk by the hash of the source,
see :mod:`octocosim.native.build_cache`) and returns :class:`CompiledFunction` objects
that call the generated entry point ``fname(arg, res, iw, w, mem)`` directly
through :mod:`ctypes`.  All argument and work buffers are allocated once, so
a call is: copy inputs into the preallocated numpy buffers, one foreign call,
read the output buffers.

A :class:`CompiledFunction` is not re-entrant: its buffers are reused, so
use one instance per thread.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path
from typing import Sequence

import casadi as ca
import numpy as np

from .build_cache import cached_build, content_hash
from .compiler import compile_shared_library, find_c_compiler

__all__ = ["CompiledFunction", "compile_functions", "generate_c", "inline_min_max"]

_LIBS: dict[str, ctypes.CDLL] = {}  # keep loaded libraries alive for the session


def generate_c(functions: Sequence[ca.Function], name: str) -> str:
    """C source (with ``casadi_real`` = double, ``casadi_int`` = long long) for `functions`.

    Each function gets a one-argument entry point ``octo_call_<name>`` besides CasADi's own.

    Parameters
    ----------
    functions : sequence of casadi.Function
        The functions, by their names in the C.
    name : str
        Name of the C file CasADi's generator writes (``<name>.c``).

    Examples
    --------
    >>> x = ca.SX.sym("x")
    >>> "int sq(" in generate_c([ca.Function("sq", [x], [x * x])], "demo")
    True
    """
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False, "casadi_real": "double",
                                          "casadi_int": "long long", "verbose": False})
    for f in functions:
        gen.add(f)
    source = inline_min_max(gen.dump())
    # One-argument entry points: Python passes a single prebuilt pointer block per call,
    # which costs far less in ctypes than passing five arguments.
    source += "\ntypedef struct { const casadi_real** arg; casadi_real** res; casadi_int* iw; casadi_real* w; } octo_mem;\n"
    for f in functions:
        source += (f"CASADI_SYMBOL_EXPORT int octo_call_{f.name()}(const octo_mem* m) "
                   f"{{ return {f.name()}(m->arg, m->res, m->iw, m->w, 0); }}\n")
    return source


def inline_min_max(source: str) -> str:
    """CasADi-generated C with ``casadi_fmax``/``casadi_fmin`` written out instead of calling libm.

    Without ``-ffinite-math-only`` a compiler may not turn ``fmax`` into an instruction, so
    every one is a call through the PLT, and the registers around it are spilled: in the
    object's contact model that was a third of the time of a right-hand side.  The
    replacements keep C99's semantics (a NaN argument yields the other argument), and the
    results are bit for bit the same.

    Parameters
    ----------
    source : str
        What :meth:`casadi.CodeGenerator.dump` returned.

    Examples
    --------
    >>> x, y = ca.SX.sym("x"), ca.SX.sym("y")
    >>> g = ca.CodeGenerator("demo.c", {"with_header": False})
    >>> g.add(ca.Function("f", [x, y], [ca.fmax(x, y) + ca.fmin(x, y)]))
    >>> c = inline_min_max(g.dump())
    >>> "return fmax(" in c, "(x > y || y != y) ? x : y" in c
    (False, True)
    """
    return (source.replace("  return fmax(x, y);", "  return (x > y || y != y) ? x : y;")
            .replace("  return fmin(x, y);", "  return (x < y || y != y) ? x : y;"))


def _dense(f: ca.Function) -> ca.Function:
    """`f` with dense outputs, so every output buffer is a plain column-major array."""
    for i in range(f.n_out()):
        if not f.sparsity_out(i).is_dense():
            break
    else:
        return f
    ins = f.sx_in() if f.is_a("SXFunction") else f.mx_in()
    outs = [ca.densify(o) for o in f.call(ins)]
    return ca.Function(f.name(), ins, outs, f.name_in(), f.name_out())


def _view(flat: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Column vectors as 1-D arrays, matrices as column-major 2-D views of `flat`."""
    return flat if shape[1] == 1 else flat.reshape(shape, order="F")


class CompiledFunction:
    """One compiled CasADi function with preallocated input/output buffers.

    Parameters
    ----------
    lib : ctypes.CDLL
        The loaded library holding the function's generated C (from :func:`generate_c`).
    fun : casadi.Function
        The function; its name finds the entry points, its sparsity sizes the buffers.

    Attributes
    ----------
    inputs : list of numpy.ndarray
        One buffer per input: 1-D for column vectors, else a column-major
        2-D view on a flat buffer; write into them (``f.inputs[0][:] = x``) then call.
    outputs : list of numpy.ndarray
        One buffer per output, overwritten by each call.

    Examples
    --------
    >>> x = ca.SX.sym("x", 2)
    >>> f, = compile_functions([ca.Function("norm2", [x], [ca.dot(x, x)])], "doc_norm2")
    >>> f.inputs[0][:] = [3.0, 4.0]
    >>> f()
    >>> float(f.outputs[0][0])
    25.0
    """

    def __init__(self, lib: ctypes.CDLL, fun: ca.Function):
        self.name = fun.name()
        self.function = fun
        work = getattr(lib, f"{self.name}_work")
        work.argtypes = [ctypes.POINTER(ctypes.c_longlong)] * 4
        sizes = [ctypes.c_longlong() for _ in range(4)]
        if work(*[ctypes.byref(s) for s in sizes]) != 0:
            raise RuntimeError(f"{self.name}_work failed")
        sz_arg, sz_res, sz_iw, sz_w = (max(int(s.value), 1) for s in sizes)
        self._flat_in = [np.zeros(fun.nnz_in(i)) for i in range(fun.n_in())]
        self._flat_out = [np.zeros(fun.nnz_out(i)) for i in range(fun.n_out())]
        self.inputs = [_view(b, fun.size_in(i)) for i, b in enumerate(self._flat_in)]
        self.outputs = [_view(b, fun.size_out(i)) for i, b in enumerate(self._flat_out)]
        self._iw = np.zeros(sz_iw, dtype=np.int64)
        self._w = np.zeros(sz_w)
        arg = (ctypes.c_void_p * sz_arg)(*[b.ctypes.data for b in self._flat_in])
        res = (ctypes.c_void_p * sz_res)(*[b.ctypes.data for b in self._flat_out])
        self._mem = (ctypes.c_void_p * 4)(ctypes.addressof(arg), ctypes.addressof(res),
                                          self._iw.ctypes.data, self._w.ctypes.data)
        c = getattr(lib, f"octo_call_{self.name}")
        c.restype = ctypes.c_int
        c.argtypes = None
        self._keep = (lib, arg, res)
        self._entry = c
        #: Zero-argument callable that evaluates once; returns non-zero on failure.
        self.raw_call = functools.partial(c, self._mem)

    def native(self) -> tuple[int, int]:
        """``(entry point, memory block)`` addresses, for C that calls this function itself.

        The entry point is ``int octo_call_<name>(const octo_mem *mem)``; the
        memory block points at the same :attr:`inputs` and :attr:`outputs`
        buffers, so a call from C reads and writes them exactly as
        :meth:`__call__` does.
        """
        return ctypes.cast(self._entry, ctypes.c_void_p).value, ctypes.addressof(self._mem)

    def __call__(self) -> None:
        """Evaluate with the current contents of :attr:`inputs` into :attr:`outputs`."""
        if self.raw_call():
            raise RuntimeError(f"compiled function {self.name} returned an error")

    def evaluate(self, *args) -> list[np.ndarray]:
        """Convenience call: copy `args` into the inputs, evaluate, return output copies."""
        for buf, a in zip(self.inputs, args):
            buf[...] = np.reshape(a, buf.shape, order="F")
        self()
        return [o.copy() for o in self.outputs]


def compile_functions(functions: Sequence[ca.Function], name: str, opt: str = "-O2") -> list[CompiledFunction]:
    """Generate, compile (or reuse from the cache) and load `functions`.

    Parameters
    ----------
    functions : sequence of casadi.Function
        Functions with distinct names; sparse outputs are densified.
    name : str
        Stem of the generated C file and library.
    opt : str
        Optimisation flag for the compiler.

    Returns
    -------
    list of CompiledFunction, in the order of `functions`.

    Raises
    ------
    octocosim.errors.CompilerError
        If no C compiler is available or compilation fails.
    """
    funs = [_dense(f) for f in functions]
    source = generate_c(funs, name)
    cc = find_c_compiler()
    key = content_hash(source, opt, cc, name)

    def build(tmp: Path) -> None:
        src = tmp / f"{name}.c"
        src.write_text(source)
        compile_shared_library([src], tmp / f"{name}.so", opt=opt)

    lib_path = str(cached_build("casadi", key, build) / f"{name}.so")
    lib = _LIBS.get(lib_path)
    if lib is None:
        lib = _LIBS[lib_path] = ctypes.CDLL(lib_path)
    return [CompiledFunction(lib, f) for f in funs]
