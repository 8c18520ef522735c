"""Compiled loops: numba when it is installed (the `fast` extra) and not turned off.

One source per formula: a formula (eq. 9's weights, eq. 8's rate, Table I's index, the
arena's move) is one plain Python function, with explicit loops over its small sequences,
that the scalar method calls as Python and a batched loop calls once per robot. A module
holds its batched loops in a `Kernels`: on first use numba compiles them, and compiles the
formulas they call into them because `Kernels` registers each formula with numba first
(`numba.extending.register_jitable`), which leaves the module global the scalar method calls
the Python function (it pays no dispatch). Without numba the loops run as Python over the
same functions. Scalar and batched numbers agree bit for bit because they are the same code.

`numba()` is the numba module, or None without it, with ``OPNAV_NO_NUMBA=1``, or where numba
would take `exp`, `cos`, ... from a vector math library (SVML) rather than from the C library
CPython calls (their last bits may differ). `jit(fn)` compiles `fn` with the project's flags:
cached on disk, no GIL, IEEE division (a ray parallel to a segment divides by zero) and no
bounds checks. numba has no `math.remainder` and no `bisect`: `remainder` and
`bisect_right` below, CPython's algorithms, are registered as numba's (ports of the math
and bisect libraries, not of any formula). numba's `math.hypot` is the C library's, not
CPython's own algorithm: a loop calls `hypot` below instead, which is `math.hypot` in
Python and, compiled, `vector_norm2`, the port of CPython's. Nothing here imports numba
before a loop is first asked for.
"""

from __future__ import annotations

import bisect
import hashlib
import math
import os
import sys
import types
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # numba is optional: its stubs only name the options
    from numba.core.decorators import _JITOptions

_MODULE: Any = None  # None: not looked up since the last reset(); False: none
_GENERATION = 0
_REGISTERED: set[Callable] = set()  # numba keeps a registration for the life of the process
_FLAGS: _JITOptions = {"nogil": True, "error_model": "numpy"}


def numba() -> Any:
    """The numba module, or None: not installed, using SVML, or OPNAV_NO_NUMBA set to anything
    but 0 when first asked (after `reset()`, asked again)."""
    global _MODULE
    if _MODULE is None:
        _MODULE = False
        if wanted():
            try:
                import numba as module
            except ImportError:
                pass
            else:
                # (numba.config's names are set at import: no stubs know them)
                _MODULE = False if getattr(module.config, "USING_SVML", False) else module
    return _MODULE or None


def wanted() -> bool:
    """Whether OPNAV_NO_NUMBA leaves numba on (unset, empty or 0), without importing it."""
    return os.environ.get("OPNAV_NO_NUMBA", "") in ("", "0")


def reset() -> None:
    """Look OPNAV_NO_NUMBA up again, and make every `Kernels` again (for tests)."""
    global _MODULE, _GENERATION
    _MODULE, _GENERATION = None, _GENERATION + 1


def jit(fn: Callable) -> Callable:
    """`fn` compiled by numba with the project's flags (numba must be there: see `numba()`).
    A function compiled before is compiled again from its Python source."""
    return numba().njit(cache=True, **_FLAGS)(getattr(fn, "py_func", fn))


def register(formulas: Sequence[Callable]) -> None:
    """Let numba compile `formulas` (plain functions) into the loops that call them, and
    `math.remainder` and `bisect.bisect_right` as their ports below; the functions
    themselves stay as they are."""
    from numba import extending

    if math.remainder not in _REGISTERED:
        _REGISTERED.update((math.remainder, bisect.bisect_right, hypot))
        extending.overload(math.remainder, jit_options=_FLAGS)(lambda x, y: remainder)
        extending.overload(bisect.bisect_right, jit_options=_FLAGS)(lambda a, x: bisect_right)
        extending.overload(hypot, jit_options=_FLAGS)(lambda x, y: vector_norm2)
        for fn in (two_product, fast_sum, scaled_norm2):
            extending.register_jitable(**_FLAGS)(fn)
    for fn in formulas:
        if fn not in _REGISTERED:
            _REGISTERED.add(fn)
            extending.register_jitable(**_FLAGS)(fn)


class Kernels:
    """A module's batched loops: `kernels()` is the functions `names` of the module's
    `namespace` (its `globals()`) compiled, in that order, or None without numba; `loops()`
    is the same, or the Python functions themselves. The `formulas` they call, from any
    module, are registered first (`register`). Nothing is compiled or imported before the
    first call."""

    def __init__(
        self,
        namespace: dict[str, Any],
        names: Sequence[str],
        formulas: Sequence[Callable] = (),
    ) -> None:
        self.namespace, self.names, self.formulas = namespace, tuple(names), tuple(formulas)
        self._made: tuple | None = None
        self._generation = -1

    def __call__(self) -> tuple | None:
        if self._generation != _GENERATION:
            self._generation, self._made = _GENERATION, None
            if numba() is not None:
                register(self.formulas)
                forget_stale(self.namespace, self.names, self.formulas)
                self._made = tuple(jit(self.namespace[name]) for name in self.names)
        return self._made

    def loops(self) -> tuple:
        """The compiled loops, or without numba the Python functions (the same numbers)."""
        return self() or tuple(self.namespace[name] for name in self.names)


def code_digest(functions: Sequence[Callable]) -> str:
    """A digest of the functions' code (bytecode, constants, names), nested code included."""
    h = hashlib.sha256()
    todo = [getattr(fn, "py_func", fn).__code__ for fn in functions]
    while todo:
        code = todo.pop()
        h.update(code.co_code)
        h.update(repr(code.co_names).encode())
        for const in code.co_consts:
            if isinstance(const, types.CodeType):
                todo.append(const)
            else:
                h.update(repr(const).encode())
    return h.hexdigest()


def forget_stale(namespace: dict[str, Any], names: Sequence[str], formulas: Sequence[Callable]) -> None:
    """Remove the on-disk caches of a module's loops `names` when they or the formulas they
    call changed since they were cached. numba's cache of a loop is keyed on the loop's own
    source file only: a formula edited in another module would leave the loop compiled with
    the old formula. The digest of loops and formulas (`code_digest`) is kept beside the
    caches, in the `__pycache__` folder numba writes them to, and covers the library ports
    below (`PORTS`), which any loop may call; where that folder cannot be written, numba
    caches elsewhere and nothing is removed."""
    source = namespace.get("__file__")
    if not source:
        return
    folder, stem = Path(source).parent / "__pycache__", Path(source).stem
    stamp = folder / f"{stem}.{names[0]}.kernels-digest"
    digest = code_digest([*(namespace[n] for n in names), *formulas, *PORTS])
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    try:
        for name in names:
            for cached in folder.glob(f"{stem}.{name}-*.nb[ic]"):
                cached.unlink(missing_ok=True)
        folder.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:
        return


def remainder(x, y):  # pragma: no cover - compiled
    # CPython's m_remainder for finite x and y != 0: IEEE 754 remainder, which is exact
    # (so is fmod, which numba takes from numpy).
    absx, absy = abs(x), abs(y)
    m = np.fmod(absx, absy)
    c = absy - m
    if m < c:
        r = m
    elif m > c:
        r = -c
    else:  # half-way: the even multiple
        r = m - 2.0 * np.fmod(0.5 * (absx - m), absy)
    return math.copysign(1.0, x) * r


def bisect_right(a, x):  # pragma: no cover - compiled
    # CPython's bisect.bisect_right without lo and hi: the number of items <= x, by its
    # own comparisons (x < a[mid]).
    lo, hi = 0, len(a)
    while lo < hi:
        mid = (lo + hi) // 2
        if x < a[mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo


def hypot(x: float, y: float) -> float:
    """`math.hypot(x, y)`; compiled, `vector_norm2` (its port), which gives the same floats."""
    return math.hypot(x, y)


#: The smallest normal double (C's DBL_MIN).
DBL_MIN = 2.2250738585072014e-308
#: Veltkamp's splitting constant for doubles, 2**27 + 1.
SPLITTER = 134217729.0


#: CPython before 3.12 sums a norm below 2**-1024 over its largest coordinate instead of
#: scaling it up by DBL_MIN (mathmodule.c's vector_norm).
SUBNORMAL_OVER_MAX = sys.version_info < (3, 12)


def vector_norm2(x, y):
    # CPython's math.hypot(x, y) (mathmodule.c's vector_norm for two coordinates): the
    # squares summed exactly as a double-length number from 1.0 (Neumaier), the square root
    # with one differential correction. tests/core/test_compiled.py holds it to the running
    # interpreter's math.hypot (3.11's here; the DBL_MIN branch is 3.12's to 3.14's source).
    x, y = abs(x), abs(y)
    if math.isinf(x) or math.isinf(y):
        return math.inf
    if math.isnan(x) or math.isnan(y):
        return math.nan
    top = x if x > y else y
    if top == 0.0:
        return top
    if math.frexp(top)[1] >= -1023:
        return scaled_norm2(x, y, top)
    if not SUBNORMAL_OVER_MAX:  # scaled up by DBL_MIN, then as a normal norm
        return DBL_MIN * scaled_norm2(x / DBL_MIN, y / DBL_MIN, top / DBL_MIN)
    csum, frac = 1.0, 0.0
    for v in (x / top, y / top):
        old = csum
        csum += v * v
        frac += (old - csum) + v * v
    return top * math.sqrt(csum - 1.0 + frac)


def two_product(a, b):
    # a * b as hi + lo exactly (Dekker's product of Veltkamp's halves: the lo that CPython's
    # dl_mul gets from fma), for the |a|, |b| < 2 of vector_norm.
    hi = a * b
    c = SPLITTER * a
    ah = c - (c - a)
    al = a - ah
    c = SPLITTER * b
    bh = c - (c - b)
    bl = b - bh
    return hi, ((ah * bh - hi) + ah * bl + al * bh) + al * bl


def fast_sum(a, b):
    # a + b as hi + lo exactly, for |a| >= |b| (CPython's dl_fast_sum).
    hi = a + b
    return hi, (a - hi) + b


def scaled_norm2(x, y, top):
    # vector_norm's loop and correction, for x, y >= 0 and top = max(x, y) normal.
    scale = math.ldexp(1.0, -math.frexp(top)[1])
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    hi, lo = two_product(x * scale, x * scale)
    csum, low = fast_sum(csum, hi)
    frac1 += lo
    frac2 += low
    hi, lo = two_product(y * scale, y * scale)
    csum, low = fast_sum(csum, hi)
    frac1 += lo
    frac2 += low
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = two_product(-h, h)
    csum, low = fast_sum(csum, hi)
    frac1 += lo
    frac2 += low
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)
    return h / scale


#: The library ports above, registered for every loop (`register`): part of every loop's digest.
PORTS = (remainder, bisect_right, vector_norm2, two_product, fast_sum, scaled_norm2)
