"""Sleep in the kernel until a 32-bit word in shared memory changes: Linux futexes through ctypes.

A block's reader that waits for the next write calls :func:`wait` on the low half of the block's
publish counter; the writer bumps the counter and calls :func:`wake`. The kernel checks the word
and queues the waiter under one lock, and the waker takes the same lock, so a wake is never lost:
either the waiter is queued before the wake, or it sees the new value and returns at once.

The futex is a *shared* one (no ``FUTEX_PRIVATE_FLAG``): writer and readers are different
processes that map the same segment at different addresses; the kernel keys shared futexes on the
page, not the virtual address. Off Linux (or when ``syscall`` cannot be found) :data:`AVAILABLE` is
``False`` and callers poll instead.
"""

from __future__ import annotations

import ctypes
import errno
import os
import platform
import sys

FUTEX_WAIT, FUTEX_WAKE = 0, 1
_SYS_FUTEX = {"x86_64": 202, "aarch64": 98, "i686": 240, "armv7l": 240, "ppc64le": 221, "riscv64": 98}
_INT_MAX = 2**31 - 1


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def _load():
    """Two handles on ``syscall`` (one per argument list, so that ctypes converts without guessing)."""
    nr = _SYS_FUTEX.get(platform.machine())
    if not sys.platform.startswith("linux") or nr is None:
        return None, None, None
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        wait_fn, wake_fn = libc["syscall"], libc["syscall"]  # [] makes a new function object each time
    except (OSError, AttributeError):
        return None, None, None
    c = ctypes
    wait_fn.argtypes = [c.c_long, c.c_void_p, c.c_int, c.c_uint32, c.POINTER(_Timespec), c.c_void_p, c.c_int]
    wake_fn.argtypes = [c.c_long, c.c_void_p, c.c_int, c.c_int, c.c_void_p, c.c_void_p, c.c_int]
    wait_fn.restype = wake_fn.restype = c.c_long
    return wait_fn, wake_fn, nr


_wait, _wake, _NR = _load()
AVAILABLE = _wait is not None


def wait(addr: int, expected: int, timeout_s: float) -> bool:
    """Sleep while the u32 at ``addr`` equals ``expected``, at most ``timeout_s``.

    Returns ``True`` when woken or when the word already differed, ``False`` on timeout. A signal
    (SIGTERM to a role) ends the wait early; the caller re-checks its condition either way.
    """
    ts = _Timespec(int(timeout_s), int((timeout_s % 1.0) * 1e9))
    r = _wait(_NR, addr, FUTEX_WAIT, expected & 0xFFFFFFFF, ts, None, 0)
    if r == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EAGAIN, errno.EINTR):
        return True
    if err == errno.ETIMEDOUT:
        return False
    raise OSError(err, f"futex wait: {os.strerror(err)}")


def wake(addr: int) -> int:
    """Wake every process sleeping on the u32 at ``addr``; returns how many were woken."""
    r = _wake(_NR, addr, FUTEX_WAKE, _INT_MAX, None, None, 0)
    if r < 0:
        err = ctypes.get_errno()
        raise OSError(err, f"futex wake: {os.strerror(err)}")
    return int(r)
