"""Bytes the C heap holds for live allocations (glibc ``mallinfo2``: in-use chunks + mmapped blocks), in MB.

Unlike the resident set size, this drops as soon as memory is freed (RSS keeps freed pages for reuse), so a
leak shows as what stays allocated after an object is gone.  PETSc, MUMPS and numpy allocate through malloc.
"""
import ctypes


class _Mallinfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                                      "fsmblks", "uordblks", "fordblks", "keepcost")]


_libc = ctypes.CDLL("libc.so.6")
_libc.mallinfo2.restype = _Mallinfo2


def malloc_in_use_mb():
    m = _libc.mallinfo2()
    return (m.uordblks + m.hblkhd) / 2 ** 20
