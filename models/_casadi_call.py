"""Evaluating CasADi functions on numpy data without DM conversions.

CasADi's Python conversion of numpy arguments (``DM_from_array``) catches every
exception in a bare ``except`` clause, so a ``KeyboardInterrupt`` raised by a signal
handler while it runs is swallowed and the call may go on with wrong arguments; it is
also slower than the evaluation itself for large mapped functions. The numeric paths
therefore evaluate through :meth:`casadi.Function.buffer`, straight between numpy
arrays.
"""

from __future__ import annotations

from typing import Any

__all__ = ["evaluate_dense"]


def evaluate_dense(fn: Any, args: list[Any]) -> list[Any]:
    """Evaluate a CasADi function with dense numpy inputs straight into numpy outputs.

    Uses :meth:`casadi.Function.buffer` (no ``DM`` conversions, which cost more than
    the evaluation itself for large mapped functions). Every input must have the
    function's input shape; outputs must be dense (the models wrap them in
    ``ca.densify``). Returns 2-D float arrays of the output shapes.
    """
    import numpy as np

    buf, f_eval = fn.buffer()
    inputs = []
    for i, a in enumerate(args):
        arr = np.asarray(a, dtype=float)
        if arr.ndim < 2:
            arr = arr.reshape(fn.size1_in(i), fn.size2_in(i))
        if arr.shape != (fn.size1_in(i), fn.size2_in(i)):
            raise ValueError(f"input {i} has shape {arr.shape}, expected {fn.size_in(i)}")
        flat = np.ascontiguousarray(arr.ravel(order="F"))  # CasADi is column-major
        inputs.append(flat)
        buf.set_arg(i, memoryview(flat))  # type: ignore[arg-type]  # ndarray is a buffer
    outputs = []
    for j in range(fn.n_out()):
        if fn.nnz_out(j) != fn.numel_out(j):
            raise ValueError(f"output {j} of {fn.name()} is sparse; wrap it in ca.densify")
        out = np.zeros(fn.numel_out(j))
        outputs.append(out)
        buf.set_res(j, memoryview(out))  # type: ignore[arg-type]  # ndarray is a buffer
    f_eval()
    del inputs  # kept alive until after the evaluation
    return [o.reshape(fn.size2_out(j), fn.size1_out(j)).T for j, o in enumerate(outputs)]
