"""CasADi Functions called through preallocated buffers, for the simulators' hot loops.

``Function.__call__`` from Python converts every argument to a DM, allocates the results and
converts them back: 15–90 µs a call here, against 0.2 µs for the evaluation of a small SX
Function itself. :class:`Buffered` binds float64 numpy arrays to a ``FunctionBuffer`` once
(``Function.buffer``) and evaluates in place: the same evaluation (bit for bit), without the
conversions. Inputs are dense (checked); outputs that are not are densified by a wrapper.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np
from casadi import _casadi


def _dense_outputs(fn: ca.Function) -> ca.Function:
    """Return ``fn`` itself when its outputs are dense, else a wrapper with densified outputs."""
    if all(fn.sparsity_out(i).is_dense() for i in range(fn.n_out())):
        return fn
    args = [ca.MX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    outs = fn.call(args)
    return ca.Function(f"{fn.name()}_dense", args, [ca.densify(o) for o in outs],
                       fn.name_in(), fn.name_out())


class Buffered:
    """``fn`` evaluated on bound buffers: ``b(*args)`` → its outputs as numpy arrays (copies;
    vectors 1-D, matrices 2-D), the arguments' values in column-major order of each input."""

    __slots__ = ("__dict__", "_buf", "_eval", "_matrix_in", "_ret", "_shapes", "args", "fn", "name", "res")

    def __init__(self, fn: ca.Function):
        for i in range(fn.n_in()):
            if not fn.sparsity_in(i).is_dense():
                raise ValueError(f"{fn.name()}: input {fn.name_in(i)} is not dense")
        self.name = fn.name()
        self.fn = _dense_outputs(fn)
        f = self.fn
        self.args = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        self.res = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        self._matrix_in = [f.size2_in(i) > 1 for i in range(f.n_in())]
        self._shapes = [None if f.size2_out(i) == 1 else (f.size1_out(i), f.size2_out(i))
                        for i in range(f.n_out())]
        self._buf, self._eval = f.buffer()
        self._ret = functools.partial(_casadi.FunctionBuffer_ret, self._buf)  # FunctionBuffer.ret, unwrapped
        for i, a in enumerate(self.args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self._buf.set_res(i, memoryview(r))

    def evaluate(self, *args) -> None:
        """Copy ``args`` in and evaluate; the results are left in ``self.res``."""
        for dst, a, matrix in zip(self.args, args, self._matrix_in):
            if matrix:
                a = np.ravel(a, order="F")
            dst[:] = a
        self.run()

    def run(self) -> None:
        """Evaluate on the values now in ``self.args`` (written in place by the caller)."""
        self._eval()
        code = self._ret()
        if code:
            raise RuntimeError(f"evaluation of CasADi Function {self.name!r} failed (return code {code})")

    def __call__(self, *args) -> list[np.ndarray]:
        self.evaluate(*args)
        return [r.copy() if s is None else r.reshape(s, order="F").copy()
                for r, s in zip(self.res, self._shapes)]

    def first(self, *args) -> np.ndarray:
        """Return the first output alone (a copy)."""
        self.evaluate(*args)
        s = self._shapes[0]
        return self.res[0].copy() if s is None else self.res[0].reshape(s, order="F").copy()


__all__ = ["Buffered"]
