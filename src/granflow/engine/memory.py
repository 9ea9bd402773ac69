"""Where the engine's arrays live in memory: side by side in one block backed by huge
pages.

Past ~10^4 disks the per-particle arrays (some twenty of them, state and engine
bookkeeping) outgrow the core's caches, and every event reads a few entries of each at
random places. With the usual 4 KiB pages each of those reads also needs a translation the
TLB does not hold (an 18 MiB working set spans ~4600 pages, a TLB holds ~1500), and in a
virtual machine a page walk is expensive. Placing the arrays in one block advised for
2 MiB pages (Linux transparent huge pages, ``madvise``) makes the 10^5-disk box ~18 %
faster here (paired runs, same code). The placement does not change a single result.

Small systems are left alone: below :data:`MIN_POOL_BYTES` everything fits in the caches.
"""

from __future__ import annotations

import mmap

import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

#: Size of a huge page on x86-64 Linux, and the alignment of the block.
HUGE_PAGE = 2 << 20
#: Below this many bytes of arrays, no pool (they fit in the caches and the TLB anyway).
MIN_POOL_BYTES = 4 << 20
_ALIGN = 64  # each array starts on a cache line


def _aligned(nbytes: int) -> int:
    return (nbytes + _ALIGN - 1) // _ALIGN * _ALIGN


def pooled(arrays: dict[str, np.ndarray], min_bytes: int | None = None) -> dict[str, np.ndarray]:
    """C-contiguous copies of ``arrays`` (same shapes, dtypes and values) placed in one
    block of memory advised for huge pages; the arrays themselves if they total fewer
    than ``min_bytes`` (default :data:`MIN_POOL_BYTES`; nothing to gain).

    >>> a = {"x": np.arange(3.0), "k": np.ones((2, 2), np.int32)}
    >>> b = pooled(a, min_bytes=0)
    >>> [(k, v.dtype.name, v.shape, v.flags.c_contiguous) for k, v in b.items()]
    [('x', 'float64', (3,), True), ('k', 'int32', (2, 2), True)]
    >>> bool(np.all(b["x"] == a["x"])), b["x"] is a["x"], pooled(a)["x"] is a["x"]
    (True, False, True)
    """
    total = sum(_aligned(a.nbytes) for a in arrays.values())
    if total < (MIN_POOL_BYTES if min_bytes is None else min_bytes):
        return arrays
    if hasattr(mmap, "MAP_PRIVATE"):  # private: shared anonymous memory gets no huge pages
        block = mmap.mmap(-1, total + HUGE_PAGE, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
    else:
        block = mmap.mmap(-1, total + HUGE_PAGE)
    if hasattr(mmap, "MADV_HUGEPAGE"):  # Linux; elsewhere the block is ordinary memory
        try:
            block.madvise(mmap.MADV_HUGEPAGE)
        except OSError:  # transparent huge pages disabled: ordinary pages, same results
            pass
    buf = np.frombuffer(block, dtype=np.uint8)
    off = (-buf.ctypes.data) % HUGE_PAGE
    out = {}
    for name, a in arrays.items():
        v = buf[off : off + a.nbytes].view(a.dtype).reshape(a.shape)
        v[...] = a
        out[name] = v
        off += _aligned(a.nbytes)
    return out


@intrinsic
def prefetch(typingctx, arr, idx):
    """Ask the CPU to bring ``arr[idx]`` (row ``idx`` of a C-contiguous array) into its
    cache without waiting for it (``llvm.prefetch``: for reading, into every level). A
    hint only: it never faults, whatever the index, and changes no value."""
    if not isinstance(arr, types.Array):
        return None
    sig = types.void(arr, idx)

    def codegen(context, builder, signature, args):
        aryty, idxty = signature.args
        ary = context.make_array(aryty)(context, builder, args[0])
        index = [context.cast(builder, args[1], idxty, types.intp)]
        index += [context.get_constant(types.intp, 0)] * (aryty.ndim - 1)
        ptr = cgutils.get_item_pointer2(
            context,
            builder,
            ary.data,
            cgutils.unpack_tuple(builder, ary.shape, aryty.ndim),
            cgutils.unpack_tuple(builder, ary.strides, aryty.ndim),
            aryty.layout,
            index,
            wraparound=False,
            boundscheck=False,
        )
        i8p = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fn = cgutils.get_or_insert_function(
            builder.module,
            ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32]),
            "llvm.prefetch.p0i8",
        )
        builder.call(
            fn,
            [
                builder.bitcast(ptr, i8p),
                ir.Constant(i32, 0),
                ir.Constant(i32, 3),
                ir.Constant(i32, 1),
            ],
        )
        return context.get_dummy_value()

    return sig, codegen
