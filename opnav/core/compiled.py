"""Compiled kernels: numba when it is installed (the `fast` extra) and not turned off.

`numba()` is the numba module, or None without it or with ``OPNAV_NO_NUMBA=1``; `jit(fn)`
compiles `fn` with the project's flags: cached on disk, no GIL, IEEE division (a ray
parallel to a segment divides by zero) and no bounds checks. A module holds its kernels in
a `Kernels`, compiled on first use. Every kernel has an exact fallback in numpy or Python,
and the numbers are the same with or without numba.

`ufunc(fn)` is a `math` function as a compiled numpy ufunc giving the very numbers of the
`math` function, or None when there is none: `math.cos`, `sin`, `exp`, `atan2` and the
built-in `pow` call the C library as CPython does (so they are taken only when numba uses
no vector math library, whose results may differ in the last bit); `remainder` and
`degrees` are CPython's algorithms, callable from kernels too. `opnav.core.batched.exact`
uses the ufuncs. `math.hypot` has none: CPython computes it with its own algorithm.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

_MODULE: Any = None  # None: not looked up since the last reset(); False: none
_GENERATION = 0


def numba() -> Any:
    """The numba module, or None: not installed, or OPNAV_NO_NUMBA set to anything but 0
    when first asked (after `reset()`, asked again)."""
    global _MODULE
    if _MODULE is None:
        _MODULE = False
        if os.environ.get("OPNAV_NO_NUMBA", "") in ("", "0"):
            try:
                import numba as module
            except ImportError:
                pass
            else:
                _MODULE = module
    return _MODULE or None


def reset() -> None:
    """Look OPNAV_NO_NUMBA up again, and make every `Kernels` again (for tests)."""
    global _MODULE, _GENERATION
    _MODULE, _GENERATION = None, _GENERATION + 1
    _UFUNCS.clear()


def jit(fn: Callable) -> Callable:
    """`fn` compiled by numba with the project's flags (numba must be there: see `numba()`).
    A function compiled before is compiled again from its Python source."""
    return numba().njit(cache=True, nogil=True, error_model="numpy")(getattr(fn, "py_func", fn))


class Kernels:
    """A module's compiled kernels: `kernels()` is the functions `names` of the module's
    `namespace` (its `globals()`) compiled, in that order, or None without numba (or where
    `usable` is False). numba resolves a kernel's globals when it compiles it, so the
    `helpers` it calls (names in the same namespace) are compiled first and rebound there.
    A helper taken from another module needs that module's own helpers compiled: its
    `Kernels` go in `needs`, made first. Nothing is compiled or imported before the first call."""

    def __init__(
        self,
        namespace: dict[str, Any],
        names: Sequence[str],
        helpers: Sequence[str] = (),
        usable: bool = True,
        needs: Sequence[Kernels] = (),
    ) -> None:
        self.namespace, self.names, self.helpers, self.usable = namespace, tuple(names), tuple(helpers), usable
        self.needs = tuple(needs)
        self._made: tuple | None = None
        self._generation = -1

    def __call__(self) -> tuple | None:
        if self._generation != _GENERATION:
            self._generation, self._made = _GENERATION, None
            if self.usable and numba() is not None and all(need() is not None for need in self.needs):
                for name in self.helpers:
                    self.namespace[name] = jit(self.namespace[name])
                self._made = tuple(jit(self.namespace[name]) for name in self.names)
        return self._made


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


def _cos(x):  # pragma: no cover - compiled
    return math.cos(x)


def _sin(x):  # pragma: no cover - compiled
    return math.sin(x)


def _exp(x):  # pragma: no cover - compiled
    return math.exp(x)


def _atan2(y, x):  # pragma: no cover - compiled
    return math.atan2(y, x)


def _pow(x, y):  # pragma: no cover - compiled
    return x**y


def degrees(x):  # pragma: no cover - compiled
    # CPython's math.degrees: x times the constant 180 / pi.
    return x * (180.0 / math.pi)


#: math function -> (its compiled twin, how many arguments).
_TWINS: dict[Callable, tuple[Callable, int]] = {
    math.cos: (_cos, 1),
    math.sin: (_sin, 1),
    math.exp: (_exp, 1),
    math.atan2: (_atan2, 2),
    pow: (_pow, 2),
    math.pow: (_pow, 2),
    math.remainder: (remainder, 2),
    math.degrees: (degrees, 1),
}
_UFUNCS: dict[Callable, Any] = {}


def ufunc(fn: Callable) -> Any:
    """`fn`'s compiled ufunc (float64 in, float64 out, finite inputs), or None."""
    nb = numba()
    if nb is None or fn not in _TWINS or nb.config.USING_SVML:
        return None
    if fn not in _UFUNCS:
        twin, arity = _TWINS[fn]
        signature = "float64(" + ", ".join(["float64"] * arity) + ")"
        _UFUNCS[fn] = nb.vectorize([signature], cache=True)(getattr(twin, "py_func", twin)).ufunc
    return _UFUNCS[fn]
