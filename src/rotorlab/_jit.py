"""The one place that decides how kernels are compiled.

Kernels are plain Python in the subset numba compiles. ``NUMBA_DISABLE_JIT=1`` (numba's own
switch) runs every kernel as ordinary Python, so any equation can be stepped through with a
debugger.
"""

from __future__ import annotations

import ast
import ctypes
import hashlib
import math
import os
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar

import numba

from rotorlab._io import os_reason

F = TypeVar("F", bound=Callable[..., Any])

_PACKAGE = Path(__file__).parent
_STAMP = _PACKAGE / "__pycache__" / "rotorlab-kernels.sha256"


def cache_root() -> Path:
    """rotorlab's cache folder: ``$ROTORLAB_CACHE_DIR`` or ``~/.cache/rotorlab``."""
    base = os.environ.get("ROTORLAB_CACHE_DIR")
    return Path(base) if base else Path.home() / ".cache" / "rotorlab"


_PACKAGE_DIGEST: list[str] = []


def _package_hash() -> Any:
    h = hashlib.sha256(numba.__version__.encode())
    for f in sorted(_PACKAGE.rglob("*.py")):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h


def _imports(path: Path, name: str) -> list[str]:
    """The rotorlab modules a module's source imports (anywhere in it), by static reading.

    ``from M import n`` names the submodule ``M.n`` when that is a module, else ``M`` (a
    package's ``__init__`` is read only when a name is taken from it)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: list[str] = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                mod = f"{base}.{node.module}" if node.module else base
            else:
                mod = node.module or ""
            for a in node.names:
                sub = f"{mod}.{a.name}"
                out.append(sub if _module_file(sub) is not None else mod)
    return [m for m in out if m == "rotorlab" or m.startswith("rotorlab.")]


def _module_file(name: str) -> Path | None:
    """The source file of a rotorlab module, without importing it (None if not a module)."""
    if not (name == "rotorlab" or name.startswith("rotorlab.")):
        return None
    rel = Path(*name.split(".")[1:])
    for cand in (_PACKAGE / rel / "__init__.py", (_PACKAGE / rel).with_suffix(".py")):
        if cand.is_file():
            return cand
    return None


def module_closure(modules: Iterable[str]) -> list[Path]:
    """The source files of ``modules`` and of every rotorlab module they import, transitively:
    all the code a compiled loop of these modules can contain."""
    seen: dict[str, Path] = {}
    stack = list(modules)
    while stack:
        name = stack.pop()
        if name in seen:
            continue
        path = _module_file(name)
        if path is None:
            continue
        seen[name] = path
        stack += _imports(path, name)
    return sorted(set(seen.values()))


def loop_digest(source: str, modules: Iterable[str], files: Iterable[Path] = ()) -> str:
    """The cache key of a generated loop: numba's version, the loop's ``source``, every
    rotorlab file in the import closure of ``modules`` (the kernels' modules and what the
    source imports) and ``files`` (a user's kernel modules). An edit of a rotorlab module the
    loop cannot contain (the CLI, the campaign runner, …) leaves its compiled code valid."""
    h = hashlib.sha256(numba.__version__.encode())
    h.update(source.encode())
    for f in module_closure(modules):
        h.update(str(f.relative_to(_PACKAGE)).encode())
        h.update(f.read_bytes())
    for f in sorted(set(files)):
        if f.resolve().is_relative_to(_PACKAGE.resolve()):
            continue  # in the closure
        h.update(str(f.name).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def sources_digest(extra: str = "", files: Iterable[Path] = ()) -> str:
    """The one content hash behind every compiled-code cache of rotorlab.

    numba version + every rotorlab source file, plus ``extra`` text (a generated loop's
    source) and ``files`` (a user's kernel modules). numba's own cache checks only the file a
    function is defined in, not its callees', so this hash is what invalidates: the package's
    caches when any rotorlab source changes, a generated loop's name when anything it binds
    changes.
    """
    if not _PACKAGE_DIGEST:
        _PACKAGE_DIGEST.append(_package_hash().hexdigest())
    h = hashlib.sha256(_PACKAGE_DIGEST[0].encode())
    h.update(extra.encode())
    for f in sorted(set(files)):
        if f.resolve().is_relative_to(_PACKAGE.resolve()):
            continue  # already in the package hash
        h.update(str(f.name).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _invalidate_stale_caches() -> None:
    """Drop numba's cached machine code of rotorlab when any rotorlab source has changed.

    Kernels inline helpers from other modules, and numba's cache checks only the file a
    function is defined in: after an edit of, say, ``rigid_body.py`` the cached Euler plant
    (which inlines its helpers) would be stale. A hash of all sources, kept next to the
    caches, detects that; the caches are then removed and rebuilt on first use. Installed,
    read-only copies are left alone.
    """
    digest = sources_digest()
    try:
        if _STAMP.exists() and _STAMP.read_text() == digest:
            return
        for cached in _PACKAGE.rglob("__pycache__/*.nb[ic]"):
            cached.unlink(missing_ok=True)
        _STAMP.parent.mkdir(exist_ok=True)
        tmp = _STAMP.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(digest)
        tmp.replace(_STAMP)
    except OSError:  # read-only install: nothing to invalidate there
        return


_invalidate_stale_caches()

FASTMATH = frozenset({"contract"})
"""The one floating-point relaxation of every compiled function: LLVM may fuse a multiply and
an add into one FMA instruction (one rounding instead of two). Measured +10 % on the closed
loop (``benchmarks/ab_loop.py``, interleaved A/B in one process). No other fast-math flag is
set: ``nnan``/``ninf`` would let LLVM assume no NaN and delete the loop's NaN stop checks,
``reassoc`` was measured 16 % slower, ``arcp``, ``nsz`` and ``afn`` bought nothing. Every
decorator below uses the same set; LLVM fuses what it sees, so a kernel inlined into a loop
(where rotor and state loops have constant lengths) may fuse where the kernel compiled alone
does not: the Python driver agrees with the compiled loop to the last bits, not bit for bit.
Fused results differ from unfused ones in the last bits: numbers are reproducible on every
CPU with FMA (every x86-64 since 2013, every ARM64), not bit for bit on one without.
"""


def _njit(fn: Any, **options: Any) -> Any:
    """numba.njit with rotorlab's options: cached, numpy's error model (x/0 gives inf or NaN,
    which the loop's checks stop on, instead of raising), ``FASTMATH``."""
    return numba.njit(cache=True, error_model="numpy", fastmath=set(FASTMATH), **options)(fn)


def kernel(fn: F) -> F:
    """Compile ``fn`` as a cached single-vehicle block kernel.

    Kernels are inlined into the compiled loop at numba's IR level (``inline="always"``):
    calls between compiled functions pass arrays as structures with reference counting, and
    for the physics step that overhead was measured at several times the arithmetic.
    """
    return _njit(fn, inline="always")


def helper(fn: F) -> F:
    """Compile a small hot-path helper that numba inlines into its callers.

    Calls between compiled functions pass arrays as structures and count references; for
    the small helpers of the physics step that overhead is several times the arithmetic, so
    they are inlined at numba's IR level (``inline="always"``).
    """
    return _njit(fn, inline="always")


def cold(fn: F) -> F:
    """Compile a path as a separate, *not* inlined function.

    For code that is big or rarely taken: inlining the (never executed) Dryden update into the
    loop once halved the loop's speed (register pressure and lost optimisations in the hot
    path). A call costs its argument passing and reference counting where it *is* taken at
    every tick, so code bound only where it runs is inlined: the Dryden update (bound only where
    turbulence is on, +14 %) and the enabled sensing update (bound only where sensors are on:
    +6 % on the P6 batch for +3-5 s of that loop's first compile, measured once numba's
    inliner stopped copying a scope per block; before, +4 % cost +10 s and it stayed a call).
    The full KF's update, big and rarely chosen, stays a call.
    """
    return _njit(fn)


def loop(fn: F) -> F:
    """Compile a loop driver (called once per run, so not inlined); it releases the GIL, so
    Python threads can run several at once (the engine's batch threads)."""
    return _njit(fn, nogil=True)


STACK_MAX = 256
"""The largest work array (entries) :func:`scratch` puts on the stack of the compiled loop."""


def scratch(n: int, size: int) -> Any:
    """A zeroed float64 work array of ``size`` entries, for the compiled function that calls
    it (it must not be returned or kept beyond that function's run).

    ``n`` must be a compile-time constant (a literal or a module constant such as the loop's
    ``N_STATES``; anything else is a typing error). Compiled, when 1 ≤ ``n`` ≤ ``STACK_MAX``
    and ``size`` == ``n``, the array lives on the stack of the calling function (of the loop,
    for a kernel inlined into it): LLVM then knows that no other array aliases it and keeps
    its entries in registers through the inlined kernels, where numba's heap arrays carry no
    such guarantee (a store to one may change any other). Measured: the RK4 step with its
    workspaces on the stack 20 % faster (``benchmarks/step_micro.py``), the closed loop with
    its work arrays there 5 % faster. Otherwise (``n`` 0, above ``STACK_MAX``, or ``size``
    another length) it is ``np.zeros(size)``, as it always is in Python (the Python driver,
    ``NUMBA_DISABLE_JIT=1``).
    """
    import numpy as np

    return np.zeros(size)


def _register_scratch() -> None:
    """numba's typing and lowering of :func:`scratch` (lowered inline in the caller, so the
    stack memory belongs to the caller's frame)."""
    import numpy as np
    from llvmlite import ir
    from numba.core import cgutils, types
    from numba.core.imputils import impl_ret_new_ref, lower_builtin
    from numba.extending import type_callable
    from numba.np.arrayobj import make_array, populate_array

    array_t = types.Array(types.float64, 1, "C")

    def heap(n: int, size: int) -> Any:  # the heap case, compiled into the caller
        return np.zeros(size)

    @type_callable(scratch)
    def _typer(context: Any) -> Any:
        def typer(n: Any, size: Any) -> Any:
            # n must be a constant (numba then keeps its literal type)
            if isinstance(n, types.IntegerLiteral) and isinstance(size, types.Integer):
                return array_t
            return None

        return typer

    @lower_builtin(scratch, types.IntegerLiteral, types.Integer)
    def _lower(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        n = sig.args[0].literal_value
        if not 0 < n <= STACK_MAX:
            out = context.compile_internal(builder, heap, sig, args)
            return impl_ret_new_ref(context, builder, sig.return_type, out)
        f64 = context.get_data_type(types.float64)
        buf_t = ir.ArrayType(f64, n)
        buf = cgutils.alloca_once(builder, buf_t)  # in the caller's entry block: one per site
        builder.store(ir.Constant(buf_t, None), buf)
        size = context.cast(builder, args[1], sig.args[1], types.intp)
        ok = builder.icmp_signed("==", size, context.get_constant(types.intp, n))
        with builder.if_else(ok) as (on_stack, on_heap):
            with on_stack:
                ary = make_array(array_t)(context, builder)
                item = context.get_constant(types.intp, 8)
                populate_array(
                    ary,
                    data=builder.bitcast(buf, f64.as_pointer()),
                    shape=[context.get_constant(types.intp, n)],
                    strides=[item],
                    itemsize=item,
                    meminfo=None,
                )
                stack_val = ary._getvalue()
                bb_stack = builder.block
            with on_heap:
                heap_val = context.compile_internal(builder, heap, sig, args)
                bb_heap = builder.block
        phi = builder.phi(stack_val.type)
        phi.add_incoming(stack_val, bb_stack)
        phi.add_incoming(heap_val, bb_heap)
        return impl_ret_new_ref(context, builder, sig.return_type, phi)


_register_scratch()


def borrow(a: Any, b: int) -> Any:
    """Row ``b`` of the array ``a`` (``a[b]``, one dimension fewer), borrowed: compiled, the
    view carries no reference count, so making it costs no atomic operation.

    numba's ``a[b]`` of an array increments its owner's reference count (an atomic
    instruction) and decrements it when the view dies. The batch loop makes ~25 such views
    per run, which is nothing; a world's driver makes them for every vehicle at every step,
    and there the two atomics per view were ~43 % of the time (``perf``: ``NRT_incref`` and
    ``NRT_decref``, M = 16, one thread). A borrowed row is valid while ``a`` lives: the
    caller must hold ``a`` for as long as the row is used (the loop's records, held by the
    Python caller for the whole call), and must not return or keep it. ``b`` is not checked
    against the bounds (the loop's rows are in range by construction). In Python (the Python
    driver, ``NUMBA_DISABLE_JIT=1``) it is ``a[b]``.
    """
    return a[b]


def _register_borrow() -> None:
    """numba's typing and lowering of :func:`borrow`."""
    from numba.core import cgutils, types
    from numba.core.imputils import impl_ret_untracked, lower_builtin
    from numba.extending import type_callable
    from numba.np.arrayobj import make_array, populate_array

    @type_callable(borrow)
    def _typer(context: Any) -> Any:
        def typer(a: Any, b: Any) -> Any:
            if isinstance(a, types.Array) and a.ndim >= 2 and isinstance(b, types.Integer):
                return a.copy(ndim=a.ndim - 1, layout="C" if a.layout == "C" else "A")
            return None

        return typer

    @lower_builtin(borrow, types.Array, types.Integer)
    def _lower(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        in_t, out_t = sig.args[0], sig.return_type
        src = make_array(in_t)(context, builder, args[0])
        shapes = cgutils.unpack_tuple(builder, src.shape, in_t.ndim)
        strides = cgutils.unpack_tuple(builder, src.strides, in_t.ndim)
        row = context.cast(builder, args[1], sig.args[1], types.intp)
        offset = builder.mul(row, strides[0])
        base = builder.bitcast(src.data, cgutils.voidptr_t)
        data = builder.bitcast(builder.gep(base, [offset]), src.data.type)
        out = make_array(out_t)(context, builder)
        populate_array(
            out,
            data=data,
            shape=shapes[1:],
            strides=strides[1:],
            itemsize=src.itemsize,
            meminfo=None,
        )
        return impl_ret_untracked(context, builder, out_t, out._getvalue())


_register_borrow()


def window(a: Any, start: int, n: int) -> Any:
    """``a[start : start + n]`` of a 1-D array, borrowed as :func:`borrow` borrows a row (no
    reference count; valid while ``a`` lives; the bounds not checked). In Python ``a[start :
    start + n]``."""
    return a[start : start + n]


def _register_window() -> None:
    """numba's typing and lowering of :func:`window`."""
    from numba.core import types
    from numba.core.imputils import impl_ret_untracked, lower_builtin
    from numba.extending import type_callable
    from numba.np.arrayobj import make_array, populate_array

    @type_callable(window)
    def _typer(context: Any) -> Any:
        def typer(a: Any, start: Any, n: Any) -> Any:
            ok = isinstance(a, types.Array) and a.ndim == 1 and a.layout == "C"
            if ok and isinstance(start, types.Integer) and isinstance(n, types.Integer):
                return a
            return None

        return typer

    @lower_builtin(window, types.Array, types.Integer, types.Integer)
    def _lower(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        in_t = sig.args[0]
        src = make_array(in_t)(context, builder, args[0])
        start = context.cast(builder, args[1], sig.args[1], types.intp)
        n = context.cast(builder, args[2], sig.args[2], types.intp)
        out = make_array(in_t)(context, builder)
        populate_array(
            out,
            data=builder.gep(src.data, [start]),
            shape=[n],
            strides=[src.itemsize],
            itemsize=src.itemsize,
            meminfo=None,
        )
        return impl_ret_untracked(context, builder, in_t, out._getvalue())


_register_window()


def exp(x: float) -> float:
    """``math.exp(x)``; compiled, through the C library's current ``exp`` symbol (the same
    bits).

    numba binds the C math functions to the addresses its helper library was linked against;
    built on an old glibc (manylinux), its ``exp`` is glibc's SVID-compatibility wrapper
    (``exp@GLIBC_2.2.5``): a PLT jump and an error check around the one core. Here compiled
    code calls the symbol a program linked today gets (``dlsym``: ``exp@GLIBC_2.29`` on
    glibc ≥ 2.29), the same core without the wrapper, so the same bits
    (``tests/test_jit_patch.py`` checks them against ``math.exp``). Measured +1.9 % on a
    16-vehicle world, where the wakes' Gaussians are a fifth of the time
    (``benchmarks/ab_loop.py --world 16``). Where the symbol cannot be found (no glibc),
    numba's own ``math.exp``. In Python it is ``math.exp``.
    """
    return math.exp(x)


_EXP_SYMBOL = "rotorlab_exp"


def _c_exp() -> int | None:
    """The address of the C library's ``exp`` as ``dlsym`` finds it (Linux: glibc's soname,
    opened directly — ``ctypes.util.find_library`` would run ``ldconfig`` at every import),
    else None."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libm = ctypes.CDLL("libm.so.6")
        return int(ctypes.cast(libm.exp, ctypes.c_void_p).value or 0) or None
    except (OSError, AttributeError):
        return None


def _register_exp() -> None:
    """numba's typing and lowering of :func:`exp`."""
    import llvmlite.binding as ll
    from llvmlite import ir
    from numba.core import cgutils, types
    from numba.core.imputils import impl_ret_untracked, lower_builtin
    from numba.extending import type_callable

    address = _c_exp()
    if address is not None:
        ll.add_symbol(_EXP_SYMBOL, address)

    @type_callable(exp)
    def _typer(context: Any) -> Any:
        def typer(x: Any) -> Any:
            return types.float64 if isinstance(x, (types.Float, types.Integer)) else None

        return typer

    @lower_builtin(exp, types.Number)
    def _lower(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        x = context.cast(builder, args[0], sig.args[0], types.float64)
        fnty = ir.FunctionType(ir.DoubleType(), [ir.DoubleType()])
        name = _EXP_SYMBOL if address is not None else "llvm.exp.f64"
        fn = cgutils.get_or_insert_function(builder.module, fnty, name)
        fn.attributes.add("nounwind")
        fn.attributes.add("readnone")  # as LLVM's own llvm.exp: errno is not read back
        return impl_ret_untracked(context, builder, sig.return_type, builder.call(fn, [x]))


_register_exp()


class _InlinerCopies:
    """The ``copy`` module as numba's IR inliner sees it: a deep copy of one IR's blocks
    shares one copy of their scope.

    ``numba.core.inline_closurecall.InlineWorker.inline_ir`` copies a kernel's IR twice per
    inline site (numba 0.68), one block at a time with ``copy.deepcopy(block)``; every block
    refers to the same scope (the function's variables), so each block's copy copied the whole
    scope again: blocks × variables work, a quarter of a loop's first compile (profiled; numba
    issue 8989, numba-cuda PR 689). Here consecutive copies of blocks of one scope share one
    memo, which is what ``copy.deepcopy`` of all the blocks at once would do: each block is
    still a new object, the scope is copied once per IR copy (so mutating the copy leaves the
    kernel's own IR as it was), and a block of another scope, or one copied already (the
    same IR copied again), starts a new memo. Measured on
    the first compile of ``beuchat-step``, fresh processes, empty caches: 17.0/19.6 s →
    13.7/17.1 s (the machine in a slow phase); the compiled loops are the same (bit-for-bit
    logs, the whole test suite). Only the inliner's module sees this object (``install``), and
    other numba users in the process get the same bits (``tests/test_jit_patch.py``);
    every other attribute is the ``copy`` module's.
    """

    def __init__(self) -> None:
        self._scope: Any = None
        self._memo: dict[int, Any] = {}

    def deepcopy(self, x: Any, memo: dict[int, Any] | None = None) -> Any:
        import copy

        scope = getattr(x, "scope", None)
        if memo is not None or scope is None:
            return copy.deepcopy(x, memo)
        if scope is not self._scope or id(x) in self._memo:
            # the first block of an IR copy (another scope, or a block copied already: the
            # same IR copied again, which must give new objects): a new memo
            self._scope, self._memo = scope, {}
        return copy.deepcopy(x, self._memo)

    def __getattr__(self, name: str) -> Any:
        import copy

        return getattr(copy, name)

    @staticmethod
    def install() -> bool:
        """Give numba's inliner this ``copy`` (once; False where its module has none)."""
        import copy

        from numba.core import inline_closurecall as icc

        current = getattr(icc, "copy", None)
        if isinstance(current, _InlinerCopies):
            return True
        if current is not copy:  # another numba: leave it alone
            return False
        icc.copy = _InlinerCopies()  # type: ignore[assignment]
        return True


_InlinerCopies.install()


class CacheWarning(UserWarning):
    """A compiled-code cache entry could not be used or written; rotorlab went on without it
    (the numbers are the same: the cache holds only machine code)."""


_WARNED: set[str] = set()


def _warn_once(key: str, message: str) -> None:
    if key not in _WARNED:
        _WARNED.add(key)
        import warnings

        warnings.warn(message, CacheWarning, stacklevel=3)


def _entry_files(cache: Any) -> list[Path]:
    """The index and data files of one numba cache (one function), where they are."""
    cf = getattr(cache, "_cache_file", None)
    index = Path(getattr(cf, "_index_path", "") or "")
    if not index.name:
        return []
    stem = index.name.removesuffix(".nbi")
    return [index, *index.parent.glob(f"{stem}.*.nbc")]


def _guard_numba_cache() -> bool:
    """numba's disk cache, made safe to damage (once per process).

    * An entry that fails to load — a truncated or garbled ``.nbc`` (``UnpicklingError``), an
      empty ``.nbi`` (``EOFError``, which ``click`` once turned into a bare ``Aborted!``), any
      other error while reading it — is deleted, and the function compiles again and saves a
      fresh entry; a :class:`CacheWarning` says so in one line.
    * An entry that cannot be written (a full or read-only cache folder) is skipped: the
      function runs compiled but uncached, with a :class:`CacheWarning`.

    Deleting the cache folder (``cache_root()``) is always safe: it holds machine code only.
    """
    from numba.core import caching

    cls = caching.Cache
    if getattr(cls.load_overload, "_rotorlab_guard", False):
        return True
    load, save = cls.load_overload, cls.save_overload

    def load_overload(self: Any, sig: Any, target_context: Any) -> Any:
        try:
            return load(self, sig, target_context)
        except Exception as exc:  # damaged entry: discard it, compile again
            files = _entry_files(self)
            for f in files:
                try:
                    f.unlink(missing_ok=True)
                except OSError:
                    pass
            where = files[0] if files else getattr(self, "_name", "?")
            _warn_once(
                f"load:{where}",
                f"rotorlab: a damaged compiled-code cache entry ({where}: "
                f"{type(exc).__name__}) was discarded; compiling it again",
            )
            return None

    def save_overload(self: Any, sig: Any, data: Any) -> None:
        try:
            save(self, sig, data)
        except Exception as exc:  # a full or read-only cache folder: go on uncached
            reason = os_reason(exc) if isinstance(exc, OSError) else exc
            _warn_once(
                "save",
                f"rotorlab: cannot write the compiled-code cache ({reason}); running "
                "uncached (the next process compiles again)",
            )

    load_overload._rotorlab_guard = True  # type: ignore[attr-defined]
    cls.load_overload = load_overload  # type: ignore[method-assign]
    cls.save_overload = save_overload  # type: ignore[method-assign]
    return True


_guard_numba_cache()
