"""Evaluate a CasADi SX Function over many points with numpy, instruction by instruction.

``Function.map(n)`` evaluates an SX Function point by point in CasADi's virtual machine,
and its Python interface converts every numpy input to a ``DM`` and every output back;
for a map over 10^5 points both cost more than the arithmetic. :class:`NumpyEvaluator`
replays the Function's own instruction list (``Function.instruction_id`` and friends:
the same expression graph, after CasADi's common-subexpression elimination) with one
numpy ufunc per instruction over whole columns, so the values equal CasADi's to the
last bits of round-off (numpy's ``sin``/``cos`` may differ from the C library's by an
ulp). Nothing is derived or compiled: the program is read once from the Function.

Only scalar elementwise operations are supported (those of :data:`_UNARY` and
:data:`_BINARY`); a Function with anything else (calls to other Functions, ``if_else``
of matrices, ...) is refused at construction with a ``NotImplementedError`` naming the
operation, so callers can fall back to ``Function.map``.

The sine and cosine of one argument (a curve's ``cos(s)`` and ``sin(s)``, say) are one
call of the C library's ``sincos`` over the column when a caller has registered an
array version of it (:func:`set_sincos`, which the simulation layer does after checking
that it gives numpy's bits on that machine): the same values at half the cost of
numpy's two scalar loops (numpy's float64 ``sin`` and ``cos`` are the C library's).
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

_Unary = Callable[..., np.ndarray]
_Binary = Callable[..., np.ndarray]


def _twice(x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    return np.multiply(x, 2.0, out=out)


def _if_else_zero(c: np.ndarray, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    r = np.where(np.not_equal(c, 0.0), x, 0.0)
    if out is None:
        return r
    np.copyto(out, r)
    return out


#: CasADi operation code -> numpy function of one operand and ``out`` (CasADi's
#: ``casadi_math.hpp``); comparisons write 0.0 / 1.0 into a float ``out``.
_UNARY: dict[int, _Unary] = {
    ca.OP_ASSIGN: np.positive,
    ca.OP_NEG: np.negative,
    ca.OP_SQ: np.square,
    ca.OP_TWICE: _twice,
    ca.OP_INV: np.reciprocal,
    ca.OP_SQRT: np.sqrt,
    ca.OP_EXP: np.exp,
    ca.OP_LOG: np.log,
    ca.OP_SIN: np.sin,
    ca.OP_COS: np.cos,
    ca.OP_TAN: np.tan,
    ca.OP_ASIN: np.arcsin,
    ca.OP_ACOS: np.arccos,
    ca.OP_ATAN: np.arctan,
    ca.OP_SINH: np.sinh,
    ca.OP_COSH: np.cosh,
    ca.OP_TANH: np.tanh,
    ca.OP_FABS: np.abs,
    ca.OP_FLOOR: np.floor,
    ca.OP_CEIL: np.ceil,
    ca.OP_SIGN: np.sign,
    ca.OP_NOT: np.logical_not,
}
#: CasADi operation code -> numpy function of two operands and ``out``.
_BINARY: dict[int, _Binary] = {
    ca.OP_ADD: np.add,
    ca.OP_SUB: np.subtract,
    ca.OP_MUL: np.multiply,
    ca.OP_DIV: np.divide,
    ca.OP_POW: np.power,
    ca.OP_CONSTPOW: np.power,
    ca.OP_FMIN: np.fmin,
    ca.OP_FMAX: np.fmax,
    ca.OP_ATAN2: np.arctan2,
    ca.OP_HYPOT: np.hypot,
    ca.OP_COPYSIGN: np.copysign,
    ca.OP_FMOD: np.fmod,
    ca.OP_LT: np.less,
    ca.OP_LE: np.less_equal,
    ca.OP_EQ: np.equal,
    ca.OP_NE: np.not_equal,
    ca.OP_AND: np.logical_and,
    ca.OP_OR: np.logical_or,
    ca.OP_IF_ELSE_ZERO: _if_else_zero,
}

_PARTNER_OP = {ca.OP_SIN: ca.OP_COS, ca.OP_COS: ca.OP_SIN}
_Step = tuple[int, int, tuple[int, ...], float]  # (kind, output slot, operand slots, const)
_INPUT, _OUTPUT, _CONST, _UN, _BIN, _SINCOS, _PARTNER = range(7)

#: ``sincos(x, s, c)``: ``s[:] = sin(x)``, ``c[:] = cos(x)`` for float64 columns, with
#: numpy's bits (:func:`set_sincos`); ``None``: numpy's ``sin`` and ``cos``.
_SINCOS_FN: list[Callable[[np.ndarray, np.ndarray, np.ndarray], None] | None] = [None]


def set_sincos(fn: Callable[[np.ndarray, np.ndarray, np.ndarray], None] | None) -> None:
    """Register (or with ``None`` remove) the array ``sincos`` evaluators fuse pairs with.

    Parameters
    ----------
    fn : callable or None
        ``fn(x, s, c)`` writes ``sin(x)`` into ``s`` and ``cos(x)`` into ``c`` (float64,
        C-contiguous, one length): bit for bit numpy's ``sin`` and ``cos``, which the
        caller has checked.
    """
    _SINCOS_FN[0] = fn


def _fused(steps: list[_Step]) -> tuple[list[_Step], int]:
    """``steps`` with each sine and cosine of one unchanged slot as one ``sincos``.

    The first of the pair becomes ``(_SINCOS, out, (op, x, pair), 0)``, computing both
    (its own value in its slot, the partner's in extra buffer ``pair``); the second
    becomes ``(_PARTNER, out, (pair,), 0)``, which reads that buffer. Returns the
    steps and the number of pairs.
    """
    out = list(steps)
    pairs = 0
    taken: set[int] = set()
    for i, (kind, o, ins, _) in enumerate(steps):
        if kind != _UN or ins[0] not in _PARTNER_OP or i in taken:
            continue
        x = ins[1]
        if o == x:
            continue  # the argument is overwritten by its own sine: nothing to share
        for j in range(i + 1, len(steps)):
            kj, oj, insj, _ = steps[j]
            if kj == _UN and insj == (_PARTNER_OP[ins[0]], x) and j not in taken:
                out[i] = (_SINCOS, o, (ins[0], x, pairs), 0.0)
                out[j] = (_PARTNER, oj, (pairs,), 0.0)
                taken.update((i, j))
                pairs += 1
                break
            if kj != _OUTPUT and oj == x:
                break  # the argument's slot is rewritten before a partner
    return out, pairs


class NumpyEvaluator:
    """A CasADi SX Function's instruction list, evaluated over columns of points.

    Parameters
    ----------
    f : casadi.Function
        An SX Function whose inputs and outputs are dense column vectors.

    Raises
    ------
    NotImplementedError
        ``f`` is not an SX Function, has a non-dense or non-column input or output, or
        holds an operation this evaluator does not implement.
    """

    def __init__(self, f: ca.Function) -> None:
        if not f.is_a("SXFunction"):
            raise NotImplementedError(f"{f.name()} is not an SX Function")
        for what, n, sp in (
            ("input", f.n_in(), f.sparsity_in),
            ("output", f.n_out(), f.sparsity_out),
        ):
            for i in range(n):
                s = sp(i)
                if not (s.is_dense() and s.size2() == 1):
                    raise NotImplementedError(f"{f.name()} {what} {i} is not a dense column")
        self.name: str = f.name()
        self.sizes_in: tuple[int, ...] = tuple(f.nnz_in(i) for i in range(f.n_in()))
        self.sizes_out: tuple[int, ...] = tuple(f.nnz_out(i) for i in range(f.n_out()))
        self._n_work = int(f.sz_w())
        steps: list[_Step] = []
        for k in range(f.n_instructions()):
            op = f.instruction_id(k)
            ins = tuple(int(i) for i in f.instruction_input(k))
            outs = tuple(int(i) for i in f.instruction_output(k))
            if op == ca.OP_INPUT:  # w[o] = arg[ins[0]][ins[1]]
                steps.append((_INPUT, outs[0], ins, 0.0))
            elif op == ca.OP_OUTPUT:  # res[outs[0]][outs[1]] = w[ins[0]]
                steps.append((_OUTPUT, ins[0], outs, 0.0))
            elif op == ca.OP_CONST:
                steps.append((_CONST, outs[0], (), float(f.instruction_constant(k))))
            elif op in _UNARY:
                steps.append((_UN, outs[0], (op, ins[0]), 0.0))
            elif op in _BINARY:
                steps.append((_BIN, outs[0], (op, ins[0], ins[1]), 0.0))
            else:
                names = {getattr(ca, a): a for a in dir(ca) if a.startswith("OP_")}
                raise NotImplementedError(
                    f"{self.name}: operation {names.get(op, op)} has no numpy equivalent here"
                )
        self._steps = steps
        self._fused_steps, self._pairs = _fused(steps)

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        """Evaluate at ``n`` points.

        Parameters
        ----------
        *args : numpy.ndarray
            One per input: shape (nnz, n) (a column per point) or (nnz,) (the same value
            at every point, e.g. the parameter vector).

        Returns
        -------
        list of numpy.ndarray
            One per output, shape (nnz, n) with ``n`` the largest point count given
            (1 if every input is a single column).
        """
        if len(args) != len(self.sizes_in):
            raise ValueError(f"{self.name} takes {len(self.sizes_in)} inputs, got {len(args)}")
        cols: list[np.ndarray] = []
        n = 1
        for i, (a, size) in enumerate(zip(args, self.sizes_in, strict=True)):
            arr = np.asarray(a, dtype=float)
            if arr.ndim == 1:
                arr = arr[:, None]
            if arr.ndim != 2 or arr.shape[0] != size:
                raise ValueError(
                    f"{self.name} input {i} must have {size} rows, got shape {np.shape(a)}"
                )
            if arr.shape[1] != 1:
                if n != 1 and arr.shape[1] != n:
                    raise ValueError(f"{self.name}: inputs disagree on the number of points")
                n = arr.shape[1]
            cols.append(arr)
        res = [np.empty((size, n)) for size in self.sizes_out]
        # one buffer per work slot, written in place: no allocation per instruction
        buf = np.empty((self._n_work, n))
        w: list[np.ndarray | float] = [0.0] * self._n_work
        sincos = _SINCOS_FN[0] if self._pairs and n > 1 else None
        steps = self._steps if sincos is None else self._fused_steps
        extra = np.empty((self._pairs, n)) if sincos is not None else buf[:0]
        partner: list[np.ndarray | float] = [0.0] * self._pairs  # the second of each pair
        for kind, o, ins, const in steps:
            if kind == _SINCOS:
                x = w[ins[1]]
                if isinstance(x, np.ndarray):
                    assert sincos is not None
                    first, second = (buf[o], extra[ins[2]])
                    s_out, c_out = (first, second) if ins[0] == ca.OP_SIN else (second, first)
                    sincos(np.ascontiguousarray(x), s_out, c_out)
                    w[o], partner[ins[2]] = first, second
                else:  # a shared value: both as numpy computes them
                    w[o] = float(_UNARY[ins[0]](x))
                    partner[ins[2]] = float(_UNARY[_PARTNER_OP[ins[0]]](x))
            elif kind == _PARTNER:
                w[o] = partner[ins[0]]
            elif kind == _UN:
                x = w[ins[1]]
                if isinstance(x, np.ndarray):
                    w[o] = _UNARY[ins[0]](x, out=buf[o])
                else:  # a value shared by every point (a parameter, a constant)
                    w[o] = float(_UNARY[ins[0]](x))
            elif kind == _BIN:
                x, y = w[ins[1]], w[ins[2]]
                if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
                    w[o] = _BINARY[ins[0]](x, y, out=buf[o])
                else:
                    w[o] = float(_BINARY[ins[0]](x, y))
            elif kind == _INPUT:
                row = cols[ins[0]][ins[1]]
                w[o] = float(row[0]) if row.size == 1 else row
            elif kind == _CONST:
                w[o] = const
            else:  # _OUTPUT: o is the work slot, ins the (output, nonzero) pair
                res[ins[0]][ins[1]] = w[o]
        return res
