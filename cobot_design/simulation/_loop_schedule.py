"""The step's instructions in critical-path-first order for the C loop: same values, less time.

CasADi emits an SX Function's instructions in the order of a depth-first walk from its
outputs, and the C compiler at ``-O2`` keeps much of that order (x86 has no scheduling
pass before register allocation there). The processor's reorder window sees only a
stretch of a few hundred instructions of it, so work off the sample's critical path that
sits early in the list (the energies' quadrature, the logged signals) holds back the
chain the next sample waits for: orders of the same step were measured from 0.94x to
1.17x the time of CasADi's (``docs/benchmarks.md``, "The sample loop against its floor").

:func:`critical_path_first` lists the instructions by decreasing *height*, the longest
path of latencies (:data:`LATENCY`, rough cycle counts) from an instruction to any
output. That is a topological order (an instruction is higher than each one that reads
it), the classic list-scheduling priority. It returns the step with that list of values
as an extra first output (``order``), which CasADi's walk visits first, so the generated
C computes the values in this order; :func:`strip_order_output` removes that output's
stores from the C. The operations and their operands are the step's own SX nodes, so
every value is the same bit for bit: only the order of independent instructions changes
(checked at one point by :func:`critical_path_first`, and by the tests over whole runs).
"""

from __future__ import annotations

import re
from typing import Any

import casadi as ca
import numpy as np

__all__ = [
    "LATENCY",
    "Instruction",
    "critical_path_first",
    "instruction_table",
    "strip_order_output",
]

#: Rough latency (cycles) of an SX operation in the compiled step, for ordering only;
#: any other operation counts 3 (an addition or a product), constants and inputs 0.
LATENCY: dict[int, int] = {
    ca.OP_NEG: 1,
    ca.OP_FABS: 1,
    ca.OP_FMIN: 2,
    ca.OP_FMAX: 2,
    ca.OP_DIV: 13,
    ca.OP_INV: 13,
    ca.OP_SQRT: 20,
    ca.OP_FLOOR: 10,
    ca.OP_CEIL: 10,
    ca.OP_CALL: 100,  # a table lookup, a spline's cell (at 40 a path-indexed loop: 2% slower)
    **{op: 40 for op in (ca.OP_SIN, ca.OP_COS, ca.OP_TAN, ca.OP_EXP, ca.OP_LOG)},
    **{op: 60 for op in (ca.OP_ASIN, ca.OP_ACOS, ca.OP_ATAN, ca.OP_ATAN2, ca.OP_POW)},
}

_STORE = re.compile(r"^  if \(res\[0\]!=0\) res\[0\]\[\d+\]=a\d+;\n", re.MULTILINE)


#: One instruction of an SX Function: ``(operation, operands, results)``, the
#: ``instruction_id``, ``instruction_input`` and ``instruction_output`` of CasADi.
Instruction = tuple[int, list[int], list[int]]


def instruction_table(f: ca.Function) -> list[Instruction]:
    """Every instruction of the SX Function ``f``, read once (3 calls into CasADi each).

    Parameters
    ----------
    f : casadi.Function
        An SX Function.

    Returns
    -------
    list of tuple
        ``(operation, operands, results)`` per instruction: for an input the operands are
        ``(input, entry)``, for an output the results ``(output, entry)``, otherwise work
        slots.
    """
    return [
        (f.instruction_id(k), f.instruction_input(k), f.instruction_output(k))
        for k in range(f.n_instructions())
    ]


def _program(
    f: ca.Function, table: list[Instruction]
) -> tuple[list[Any], list[list[int]], list[list[ca.SX]]] | None:
    """The value of each instruction, what it reads and the outputs; None if not plain SX.

    A call (of another Function: a spline's cells, a table lookup) writes several work
    slots, each one of its outputs (the call node's ``get_output``); the call itself gets
    no value (``None``): CasADi's walk places it before its first reader. An input gets
    none either (it is not ordered), unless an output is that input.
    """
    nodes: list[Any] = f.instructions_sx().elements()  # SXElem, untyped in the stubs
    outs: list[list[ca.SX]] = [[ca.SX(0)] * f.nnz_out(i) for i in range(f.n_out())]
    value: list[Any] = []  # SXElem or None
    reads: list[list[int]] = []
    holds: dict[int, tuple[int, Any]] = {}  # work slot -> (instruction, value) it holds
    for k, (op, ins, out) in enumerate(table):
        if op == ca.OP_OUTPUT:
            src, held = holds[ins[0]]
            if isinstance(held, tuple):  # an input entry as it is
                held = f.sx_in(held[0]).nz[held[1]]
            outs[out[0]][out[1]] = held
            value.append(None)
            reads.append([src])
            continue
        if op == ca.OP_INPUT:  # operands (input, entry)
            value.append(None)
            reads.append([])
            holds[out[0]] = (k, (ins[0], ins[1]))
            continue
        reads.append([holds[i][0] for i in ins])  # a constant has none
        if op == ca.OP_CALL:
            value.append(None)
            for i, o in enumerate(out):
                holds[o] = (k, nodes[k].get_output(i))
            continue
        if len(ins) > 2:  # an operation of more operands: leave the order to CasADi
            return None
        value.append(nodes[k])
        holds[out[0]] = (k, nodes[k])
    return value, reads, outs


def critical_path_first(
    step: ca.Function, table: list[Instruction] | None = None
) -> ca.Function | None:
    """``step`` with an extra first output that puts its instructions critical path first.

    Parameters
    ----------
    step : casadi.Function
        An SX Function of dense inputs and outputs.
    table : list of tuple, optional
        Its :func:`instruction_table`, if read already.

    Returns
    -------
    casadi.Function or None
        ``(inputs of step) -> (order, outputs of step)``, the same name, where ``order``
        lists the step's values by decreasing height (module notes); ``None`` when
        ``step`` is not a plain SX Function, or the reordered one does not run the same
        operations or give the same outputs bit for bit at a test point.
    """
    if not step.is_a("SXFunction"):
        return None
    table = instruction_table(step) if table is None else table
    prog = _program(step, table)
    if prog is None:
        return None
    value, reads, outs = prog
    n = len(value)
    ops = [op for op, _, _ in table]
    height = [0] * n
    for k in range(n - 1, -1, -1):  # readers come after what they read
        lat = 0 if ops[k] in (ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST) else LATENCY.get(ops[k], 3)
        height[k] += lat
        for r in reads[k]:
            height[r] = max(height[r], height[k])
    ranked = sorted(
        (k for k in range(n) if value[k] is not None and ops[k] != ca.OP_CONST),
        key=lambda k: (-height[k], k),
    )
    order = ca.vertcat(*[value[k] for k in ranked]) if ranked else ca.SX(0, 1)
    names_in = [step.name_in(i) for i in range(step.n_in())]
    names_out = ["order", *(step.name_out(i) for i in range(step.n_out()))]
    ordered = ca.Function(
        step.name(),
        step.sx_in(),
        [order, *(ca.vertcat(*o) if o else ca.SX(0, 1) for o in outs)],
        names_in,
        names_out,
    )
    # the same work, nothing computed twice: one more instruction per entry of the order
    # (its store), and no other
    if ordered.n_instructions() != step.n_instructions() + ordered.nnz_out(0):
        return None
    rng = np.random.default_rng(0)
    point = [rng.uniform(0.1, 1.0, step.nnz_in(i)) for i in range(step.n_in())]
    want, got = step.call(point), ordered.call(point)[1:]
    for a, b in zip(want, got, strict=True):
        if not np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True):
            return None
    return ordered


def strip_order_output(src: str, ordered: ca.Function) -> str | None:
    """The generated C of ``ordered`` without the stores of its ``order`` output.

    Parameters
    ----------
    src : str
        C generated for ``ordered`` (:func:`critical_path_first`).
    ordered : casadi.Function
        The Function it was generated from.

    Returns
    -------
    str or None
        ``src`` without the ``res[0]`` stores of ``ordered``'s own body (the Functions it
        calls keep theirs), or ``None`` if they are not exactly one per entry of
        ``order`` in CasADi's usual form.
    """
    start = src.find(f"/* {ordered.name()}:(")
    end = src.find("\n}\n", start)
    if start < 0 or end < 0:
        return None
    body, count = _STORE.subn("", src[start:end])
    if count != ordered.nnz_out(0) or "res[0]" in body:
        return None
    return src[:start] + body + src[end:]
