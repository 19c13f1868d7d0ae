"""Batched interval evaluation of a CasADi SX function.

CasADi has no interval type (its issue #1879), but an ``SXFunction`` exposes its
straight-line program: ``n_instructions``, and per instruction ``instruction_id`` (an
``OP_*`` code), ``instruction_input``, ``instruction_output`` and
``instruction_constant``. :class:`IntervalFunction` reads that program once and runs it
on many interval boxes at once, one numpy row per work-vector slot, with the
outward-rounded operations of :mod:`rctcert.prove.intervals`. The result encloses the
exact (real) range of every output over each box.

Two rewrites keep the enclosures tighter without losing soundness: ``x·x`` (one slot
times itself) is evaluated as ``sqr``, and a product or sum with a slot that holds a
float constant uses the cheaper, equally tight ``scale``/``shift``. Which slots hold
constants is known statically, since the program has no branches.

Two backends run the same program: a compiled virtual machine
(:mod:`rctcert.native.interval_vm`, one C routine for every function, fed the program as
flat arrays) and numpy, one call per operation and row. They agree bit for bit, except
that sin/cos end values come from the C libm instead of numpy's (both widened by
``TRIG_ULPS``; on glibc they are the same calls). ``backend="auto"`` takes C when it can be
compiled.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

from rctcert.native import interval_vm
from rctcert.prove import intervals as iv

_UNARY: dict[int, Callable[[np.ndarray, np.ndarray], iv.Pair]] = {
    ca.OP_NEG: iv.neg, ca.OP_SQ: iv.sqr, ca.OP_TWICE: iv.twice, ca.OP_SIN: iv.sin,
    ca.OP_COS: iv.cos, ca.OP_SQRT: iv.sqrt, ca.OP_INV: iv.inv, ca.OP_FABS: iv.fabs,
}
_BINARY: dict[int, Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], iv.Pair]] = {
    ca.OP_ADD: iv.add, ca.OP_SUB: iv.sub, ca.OP_MUL: iv.mul, ca.OP_DIV: iv.div,
    ca.OP_FMIN: iv.fmin, ca.OP_FMAX: iv.fmax,
}
_OP_NAMES = {getattr(ca, k): k for k in dir(ca) if k.startswith("OP_")}

# Compiled instruction kinds.
_CONST, _INPUT, _OUTPUT, _COPY, _UN, _BIN, _SCALE, _SHIFT = range(8)

# Their codes in the compiled VM (rctcert/native/intervals.c's enum; _UN/_BIN per function).
_VM_CONST, _VM_INPUT, _VM_OUTPUT, _VM_COPY, _VM_SCALE, _VM_SHIFT = range(6)
_VM_OPS: dict[Callable, int] = {
    iv.neg: 10, iv.sqr: 11, iv.twice: 12, iv.sin: 13, iv.cos: 14, iv.sqrt: 15, iv.inv: 16,
    iv.fabs: 17, iv.add: 20, iv.sub: 21, iv.mul: 22, iv.div: 23, iv.fmin: 24, iv.fmax: 25,
}


def supported_operations() -> list[str]:
    """Names of the CasADi operations the interpreter evaluates."""
    codes = [*_UNARY, *_BINARY, ca.OP_CONST, ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_ASSIGN]
    return sorted(_OP_NAMES[c] for c in codes)


class IntervalFunction:
    """Interval evaluation of an SX function on a batch of boxes.

    Args:
        fn: A CasADi ``Function`` built from SX expressions (an ``SXFunction``).
        backend: ``"c"`` (the compiled VM; raises if it cannot be built), ``"numpy"``, or
            ``"auto"``: C when available (and ``RCTCERT_INTERVALS`` is not ``numpy``),
            decided at each call, so an unpickled copy decides in its own process.

    Raises:
        ValueError: ``fn`` is not an SX function, or uses an operation the interpreter
            has no sound enclosure for (the message lists the supported ones).

    """

    def __init__(self, fn: ca.Function, backend: interval_vm.Backend = "auto"):
        if not fn.is_a("SXFunction"):
            raise ValueError(f"{fn.name()!r} is not an SX function; build it from ca.SX "
                             "symbols (or call fn.expand()) for interval evaluation")
        self.function = fn
        self.n_work = int(fn.sz_w())
        self.in_nnz = [fn.nnz_in(i) for i in range(fn.n_in())]
        self.out_shapes = [(fn.size1_out(i), fn.size2_out(i)) for i in range(fn.n_out())]
        self._out_rows = [np.asarray(fn.sparsity_out(i).find(), dtype=int)
                          for i in range(fn.n_out())]  # column-major positions of nonzeros
        self._program = self._compile(fn)
        self._code = self._encode(self._program, self._out_rows)
        self._reads_unwritten = self._reads_before_writes(self._program)
        interval_vm.select(backend)  # rejects a bad name, or "c" without a compiler, now
        self.backend = backend

    @staticmethod
    def _reads_before_writes(program: list[tuple]) -> bool:
        """Whether an instruction reads a slot no earlier one wrote (numpy reads 0 there)."""
        written: set[int] = set()
        for ins_ in program:
            kind = ins_[0]
            if kind == _OUTPUT:
                reads = [ins_[3]]
            elif kind in (_COPY,):
                reads = [ins_[2]]
            elif kind in (_UN, _SCALE, _SHIFT):
                reads = [ins_[3]]
            elif kind == _BIN:
                reads = [ins_[3], ins_[4]]
            else:
                reads = []
            if any(r not in written for r in reads):
                return True
            if kind != _OUTPUT:
                written.add(ins_[1])
        return False

    @staticmethod
    def _encode(program: list[tuple], out_rows: list[np.ndarray]) -> tuple[np.ndarray, ...]:
        """The program as the VM's arrays: kind, out, a, b (int32) and constants."""
        n = len(program)
        kind, out, a, b = (np.zeros(n, dtype=np.int32) for _ in range(4))
        cst = np.zeros(n, dtype=np.float64)
        for i, ins_ in enumerate(program):
            k = ins_[0]
            out[i] = ins_[1]
            if k == _CONST:
                kind[i], cst[i] = _VM_CONST, ins_[2]
            elif k == _INPUT:
                kind[i], a[i], b[i] = _VM_INPUT, ins_[2], ins_[3]
            elif k == _OUTPUT:
                kind[i], a[i], b[i] = _VM_OUTPUT, out_rows[ins_[1]][ins_[2]], ins_[3]
            elif k == _COPY:
                kind[i], a[i] = _VM_COPY, ins_[2]
            elif k in (_SCALE, _SHIFT):
                kind[i], cst[i], a[i] = (_VM_SCALE if k == _SCALE else _VM_SHIFT), *ins_[2:]
            elif k == _UN:
                kind[i], a[i] = _VM_OPS[ins_[2]], ins_[3]
            else:
                kind[i], a[i], b[i] = _VM_OPS[ins_[2]], ins_[3], ins_[4]
        return kind, out, a, b, cst

    def _compile(self, fn: ca.Function) -> list[tuple]:
        program: list[tuple] = []
        const: dict[int, float] = {}  # slot -> value, for slots holding a constant now
        for k in range(fn.n_instructions()):
            op = fn.instruction_id(k)
            ins, outs = fn.instruction_input(k), fn.instruction_output(k)
            if op == ca.OP_OUTPUT:
                program.append((_OUTPUT, outs[0], outs[1], ins[0]))
                continue
            out = outs[0]
            value = None
            if op == ca.OP_CONST:
                value = float(fn.instruction_constant(k))
                program.append((_CONST, out, value))
            elif op == ca.OP_INPUT:
                program.append((_INPUT, out, ins[0], ins[1]))
            elif op == ca.OP_ASSIGN:
                program.append((_COPY, out, ins[0]))
                value = const.get(ins[0])
            elif op in _UNARY:
                program.append((_UN, out, _UNARY[op], ins[0]))
            elif op in _BINARY:
                a, b = ins[0], ins[1]
                if op == ca.OP_MUL and a == b:
                    program.append((_UN, out, iv.sqr, a))
                elif op in (ca.OP_MUL, ca.OP_ADD) and (a in const or b in const):
                    c, x = (const[a], b) if a in const else (const[b], a)
                    program.append((_SCALE if op == ca.OP_MUL else _SHIFT, out, c, x))
                elif op == ca.OP_SUB and b in const:
                    program.append((_SHIFT, out, -const[b], a))  # negation is exact
                else:
                    program.append((_BIN, out, _BINARY[op], a, b))
            else:
                raise ValueError(
                    f"{fn.name()!r} uses {_OP_NAMES.get(op, op)}, which has no interval "
                    f"enclosure here; supported: {', '.join(supported_operations())}")
            if value is None:
                const.pop(out, None)
            else:
                const[out] = value
        return program

    def __call__(self, *boxes: iv.Pair) -> list[iv.Pair]:
        """Enclose every output over each box.

        Args:
            boxes: One ``(lo, hi)`` pair per input of the function, each of shape
                ``(N, nnz_in)`` (a leading batch axis of N boxes).

        Returns:
            One ``(lo, hi)`` pair per output, each of shape ``(N, size1 * size2)`` with
            entries in CasADi's column-major order (structural zeros are exact zeros).

        """
        if len(boxes) != len(self.in_nnz):
            raise ValueError(f"{self.function.name()!r} takes {len(self.in_nnz)} inputs, "
                             f"got {len(boxes)}")
        ins = []
        size = None
        for i, (lo, hi) in enumerate(boxes):
            lo, hi = np.atleast_2d(np.asarray(lo, float)), np.atleast_2d(np.asarray(hi, float))
            if lo.shape != hi.shape or lo.shape[1] != self.in_nnz[i]:
                raise ValueError(f"input {i}: expected shape (N, {self.in_nnz[i]}), got "
                                 f"{lo.shape} and {hi.shape}")
            size = lo.shape[0] if size is None else size
            if lo.shape[0] != size:
                raise ValueError("every input must have the same number of boxes")
            ins.append((lo.T, hi.T))
        n = 0 if size is None else size
        outs = [(np.zeros((n, r * c)), np.zeros((n, r * c))) for r, c in self.out_shapes]
        if n > 0 and interval_vm.select(self.backend):
            trig = np.array([iv.TRIG_ULPS, iv.TRIG_MAX_ABS, iv.TRIG_MAX_WIDTH, iv.PI_LO,
                             iv.PI_HI], dtype=np.float64)
            wlo, whi = interval_vm.work_rows(self.n_work, n, zero=self._reads_unwritten)
            interval_vm.run(self._code, n, wlo, whi,
                            [(np.ascontiguousarray(lo.T), np.ascontiguousarray(hi.T))
                             for lo, hi in ins], outs, trig)
            return outs
        wlo, whi = np.zeros((self.n_work, n)), np.zeros((self.n_work, n))
        for ins_ in self._program:
            kind, out = ins_[0], ins_[1]
            if kind == _BIN:
                wlo[out], whi[out] = ins_[2](wlo[ins_[3]], whi[ins_[3]],
                                             wlo[ins_[4]], whi[ins_[4]])
            elif kind == _UN:
                wlo[out], whi[out] = ins_[2](wlo[ins_[3]], whi[ins_[3]])
            elif kind == _SCALE:
                wlo[out], whi[out] = iv.scale(ins_[2], wlo[ins_[3]], whi[ins_[3]])
            elif kind == _SHIFT:
                wlo[out], whi[out] = iv.shift(ins_[2], wlo[ins_[3]], whi[ins_[3]])
            elif kind == _CONST:
                wlo[out], whi[out] = ins_[2], ins_[2]
            elif kind == _INPUT:
                wlo[out], whi[out] = ins[ins_[2]][0][ins_[3]], ins[ins_[2]][1][ins_[3]]
            elif kind == _COPY:
                wlo[out], whi[out] = wlo[ins_[2]], whi[ins_[2]]
            else:  # _OUTPUT: (kind, output index, nonzero index, slot)
                col = self._out_rows[out][ins_[2]]
                outs[out][0][:, col], outs[out][1][:, col] = wlo[ins_[3]], whi[ins_[3]]
        return outs

    def points(self, *xs: np.ndarray) -> list[iv.Pair]:
        """Enclose the outputs at points (degenerate boxes), each input of shape (N, nnz)."""
        return self(*[(np.atleast_2d(x), np.atleast_2d(x)) for x in xs])


def evaluate(fn: ca.Function, boxes: Sequence[iv.Pair]) -> list[iv.Pair]:
    """One-shot :class:`IntervalFunction` evaluation (compiles the program every call)."""
    return IntervalFunction(fn)(*boxes)
