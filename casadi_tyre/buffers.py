"""CasADi Functions called through preallocated numpy buffers (``Function.buffer``).

Calling a Function with numpy arguments converts every argument to a DM and every result back
(``np.asarray(DM)`` goes through a Python list of the entries: ~0.25 us per entry, 40 ms for a dense
402 x 402 matrix). A buffered call writes the results straight into numpy arrays.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np


class Buffered:
    """A Function called through preallocated numpy buffers: fill :attr:`args` (the nonzeros of each
    input, column-major), call, read :attr:`res` (the nonzeros of each output); accumulates its call time."""

    def __init__(self, fn: ca.Function):
        self.fn = fn
        self.buffer, self._trigger = fn.buffer()
        self.args = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self.res = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        for i, a in enumerate(self.args):
            self.buffer.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self.buffer.set_res(i, memoryview(r))
        self.time = 0.0
        self.calls = 0

    def __call__(self):
        t0 = time.perf_counter()
        self._trigger()
        self.time += time.perf_counter() - t0
        self.calls += 1


class MappedCall:
    """A kernel mapped over ``n`` elements (``shared`` inputs not repeated), called through numpy
    buffers (``Function.buffer``: no DM conversion) with all outputs in one buffer. Inputs are given as
    arrays of the map's shapes; the outputs are the column-major nonzeros reshaped to (rows, n * cols),
    each a (C-contiguous) copy, or with :attr:`views` one copy a call and the outputs views of it."""

    views = False

    def __init__(self, kernel: ca.Function, n: int, shared: tuple[bool, ...]):
        fn = kernel.map(n, list(shared), [False] * kernel.n_out())
        self.buffer, self._trigger = fn.buffer()
        self.args = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        sizes = [fn.nnz_out(i) for i in range(fn.n_out())]
        self.out = np.zeros(sum(sizes))
        self.slices = [slice(a, a + k) for a, k in zip(np.cumsum([0] + sizes[:-1]), sizes)]
        for i, a in enumerate(self.args):
            self.buffer.set_arg(i, memoryview(a))
        for i, sl in enumerate(self.slices):
            self.buffer.set_res(i, memoryview(self.out[sl]))
        self.shapes = [fn.size_out(i) for i in range(fn.n_out())]

    def __call__(self, *inputs) -> list[np.ndarray]:
        for buf, x in zip(self.args, inputs):
            buf[:] = np.ravel(x, order="F")
        self._trigger()
        if not self.views:
            return [self.out[sl].reshape(shape, order="F").copy() for sl, shape in zip(self.slices, self.shapes)]
        o = self.out.copy()
        return [o[sl].reshape(shape, order="F") for sl, shape in zip(self.slices, self.shapes)]


class NumpyCall:
    """``fn(*arrays)`` with dense numpy inputs and outputs (each output a new dense array of its shape,
    structural zeros filled in), through a :class:`Buffered` call. An input of 1/k of its size is
    repeated k times (a mapped Function's shared column, as CasADi broadcasts it)."""

    def __init__(self, fn: ca.Function):
        for i in range(fn.n_in()):
            if not fn.sparsity_in(i).is_dense():
                raise ValueError(f"NumpyCall needs dense inputs; input {fn.name_in(i)} of {fn.name()} is sparse")
        self.call = Buffered(fn)
        self.outputs = []
        for i in range(fn.n_out()):
            sp = fn.sparsity_out(i)
            self.outputs.append((sp.shape, None if sp.is_dense() else sp.get_triplet()))

    def __call__(self, *args) -> list[np.ndarray]:
        for buf, arg in zip(self.call.args, args):
            a = np.asarray(arg, dtype=float).ravel(order="F")
            # a mapped input given once for every column (as CasADi broadcasts it): repeated
            buf[:] = a if a.size == buf.size else np.tile(a, buf.size // max(a.size, 1))
        self.call()
        out = []
        for res, (shape, triplet) in zip(self.call.res, self.outputs):
            if triplet is None:
                out.append(res.reshape(shape, order="F").copy())
            else:
                full = np.zeros(shape)
                full[triplet[0], triplet[1]] = res
                out.append(full)
        return out
