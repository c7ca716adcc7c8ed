"""rotorlab replaces the ``copy`` that numba's IR inliner uses, for every numba user in the
process (``rotorlab._jit._InlinerCopies``: a quarter of a loop's first compile). The other
users must see no difference: the same machine code, the same numbers, and a copy of an IR
that is independent of its original."""

from __future__ import annotations

import subprocess
import sys
import textwrap

USER_CODE = textwrap.dedent(
    """
    import numpy as np
    from numba import njit

    @njit(inline="always")
    def poly(x, c):
        acc = 0.0
        for k in range(c.shape[0]):
            acc = acc * x + c[k]
        return acc

    @njit(inline="always")
    def twice(x, c):
        if x > 0.5:
            return poly(x, c) + poly(1.0 - x, c)
        return poly(x, c) * 2.0

    @njit
    def user(xs, c):
        out = np.empty_like(xs)
        for i in range(xs.shape[0]):
            out[i] = twice(xs[i], c) - twice(xs[i] * 0.5, c)
        return out

    xs = np.linspace(0.0, 1.0, 101)
    c = np.array([0.3, -1.2, 2.5, 0.7])
    print(user(xs, c).tobytes().hex())
    """
)


def _run(prelude: str) -> str:
    code = prelude + USER_CODE
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300
    )
    return out.stdout.strip()


def test_another_numba_user_gets_the_same_bits_with_rotorlab_loaded():
    plain = _run("")
    patched = _run(
        "import rotorlab._jit as j\n"
        "from numba.core import inline_closurecall as icc\n"
        "assert isinstance(icc.copy, j._InlinerCopies)\n"
    )
    assert plain and plain == patched


def test_the_inliners_copy_is_independent_of_the_original_ir():
    """Each block copied anew (the same IR copied twice gives two independent copies) and a
    copy's scope shared by that copy's blocks only; every other ``copy`` attribute is the
    standard module's."""
    import copy

    from numba.core import ir

    from rotorlab._jit import _InlinerCopies

    loc = ir.Loc("f", 1)
    scope = ir.Scope(None, loc)
    a, b = ir.Block(scope, loc), ir.Block(scope, loc)
    a.append(ir.Assign(ir.Const(1.0, loc), scope.redefine("x", loc), loc))
    c = _InlinerCopies()
    a1, b1 = c.deepcopy(a), c.deepcopy(b)
    assert a1 is not a and b1 is not b and a1.scope is b1.scope and a1.scope is not scope
    a2 = c.deepcopy(a)  # the same IR again: a new copy, not the first one's
    assert a2 is not a1 and a2.scope is not a1.scope
    a1.body.clear()
    assert len(a.body) == 1 and len(a2.body) == 1  # the original and the other copy keep theirs
    assert c.copy is copy.copy and c.deepcopy(3, {}) == 3


def test_compiled_exp_is_math_exp_bit_for_bit_through_the_c_librarys_current_symbol():
    """rotorlab._jit.exp (the wakes' Gaussians) calls the C library's exp without glibc's
    compatibility wrapper: the same bits as math.exp over the whole range, the specials
    included; on Linux the compiled code calls the bound symbol, not numba's."""
    import math

    import numba
    import numpy as np

    from rotorlab import _jit

    @numba.njit
    def fill(x, out):  # type: ignore[no-untyped-def]
        for i in range(x.size):
            out[i] = _jit.exp(x[i])

    def py_exp(v: float) -> float:
        try:
            return math.exp(v)
        except OverflowError:
            return math.inf

    rng = np.random.default_rng(3)
    x = np.concatenate(
        [
            rng.uniform(-760.0, 720.0, 200_000),  # under- and overflow, subnormal results
            rng.uniform(-50.0, 1.0, 100_000),
            [np.nan, np.inf, -np.inf, 0.0, -0.0, -745.13, -745.2, -708.4, 709.78, 709.8],
        ]
    )
    out = np.empty_like(x)
    fill(x, out)
    want = np.array([py_exp(v) for v in x])
    assert np.array_equal(out.view(np.int64), want.view(np.int64))
    assert _jit.exp(-1.5) == math.exp(-1.5)  # Python: math.exp itself
    if sys.platform.startswith("linux") and _jit._c_exp() is not None:
        assert _jit._EXP_SYMBOL in fill.inspect_llvm(fill.signatures[0])
