"""A team of threads kept through a run of steps, meeting at rounds of tasks.

Below a few tens of thousands of particles an OpenMP parallel region costs as much as
the work it shares out: the threads sleep between regions and waking one takes
50-200 us, twice per step.  Here one parallel region spans a whole run of steps.  Its
first member (the driver) runs the step loop as the serial code does; where the serial
code would open a parallel region it publishes a *round* of ``count`` numbered tasks
and takes tasks itself.  The other members wait between rounds (spinning briefly, then
yielding the core, then napping) and take tasks when a round opens.

Tasks are claimed one at a time with a compare-and-swap on a word that holds the
round's number and the range of tasks not yet taken, so a member late for a round can
never take a task of the next one.  The driver takes from the front, the others from
the end.  The driver waits only for tasks somebody has claimed, never for a
member to turn up: a member that is descheduled, late, or never scheduled at all (a
threading layer that runs the region's iterations one after another) costs speed,
not progress.  A member idle for about IDLE_NAPS naps leaves the team.

Which member runs a task does not change what it computes, so a run gives the same
numbers with any number of members.

The control array (int64, :func:`control`) holds each field on its own cache line.
"""
from __future__ import annotations

import os
import platform

import numba as nb
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

#: fields of the control array, each on its own 64-byte line, then PAYLOAD_SIZE words the driver
#: writes before it opens a round and its tasks read (as float64: the array's float view)
WORD, KIND, DONE, STOP, PAYLOAD = 0, 8, 16, 24, 32
PAYLOAD_SIZE = 8
CONTROL_SIZE = PAYLOAD + PAYLOAD_SIZE
#: WORD: the round's number above TASK_BITS, the end of its untaken tasks above END_SHIFT, the front below
TASK_BITS = 32
END_SHIFT = 16
END_MASK = (1 << END_SHIFT) - 1
#: the most tasks in a round
MAX_TASKS = END_MASK
#: a waiting member spins this many times (a pause each) before it yields its core
SPINS = 4000
#: ... then yields this many times before it naps
YIELDS = 2000
#: ... then naps NAP_US microseconds at a time, and leaves after IDLE_NAPS naps
NAP_US = 50
IDLE_NAPS = 2000

_X86 = platform.machine().lower() in ("x86_64", "amd64", "i686", "i386")
#: sched_yield and usleep are POSIX (elsewhere a waiting member only spins, then leaves)
_POSIX = os.name == "posix"


def _element(context, builder, aryty, ary, idx):
    arr = context.make_array(aryty)(context, builder, ary)
    return cgutils.get_item_pointer(context, builder, aryty, arr, [idx], wraparound=False)


@intrinsic
def atomic_load(typingctx, arr, idx):
    """arr[idx] read atomically (sequentially consistent)."""
    def codegen(context, builder, sig, args):
        return builder.load_atomic(_element(context, builder, sig.args[0], args[0], args[1]), "seq_cst", 8)
    return types.int64(arr, idx), codegen


@intrinsic
def atomic_store(typingctx, arr, idx, val):
    """arr[idx] = val, atomically (sequentially consistent)."""
    def codegen(context, builder, sig, args):
        builder.store_atomic(args[2], _element(context, builder, sig.args[0], args[0], args[1]), "seq_cst", 8)
        return context.get_dummy_value()
    return types.void(arr, idx, types.int64), codegen


@intrinsic
def atomic_add(typingctx, arr, idx, val):
    """arr[idx] += val atomically; returns the value before."""
    def codegen(context, builder, sig, args):
        return builder.atomic_rmw("add", _element(context, builder, sig.args[0], args[0], args[1]), args[2],
                                  "seq_cst")
    return types.int64(arr, idx, types.int64), codegen


@intrinsic
def compare_and_swap(typingctx, arr, idx, expected, new):
    """arr[idx] = new if it holds expected (atomically); returns whether it did."""
    def codegen(context, builder, sig, args):
        ptr = _element(context, builder, sig.args[0], args[0], args[1])
        pair = builder.cmpxchg(ptr, args[2], args[3], "seq_cst", "seq_cst")
        return builder.extract_value(pair, 1)
    return types.boolean(arr, idx, types.int64, types.int64), codegen


@intrinsic
def cpu_relax(typingctx):
    """The x86 ``pause`` hint inside a spin (nothing elsewhere)."""
    def codegen(context, builder, sig, args):
        if _X86:
            fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), []),
                                                "llvm.x86.sse2.pause")
            builder.call(fn, [])
        return context.get_dummy_value()
    return types.void(), codegen


@intrinsic
def yield_core(typingctx):
    """sched_yield(): let another runnable thread have this core."""
    def codegen(context, builder, sig, args):
        if _POSIX:
            fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.IntType(32), []), "sched_yield")
            builder.call(fn, [])
        return context.get_dummy_value()
    return types.void(), codegen


@intrinsic
def nap(typingctx, us):
    """usleep(us)."""
    def codegen(context, builder, sig, args):
        if _POSIX:
            fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.IntType(32), [ir.IntType(32)]),
                                                "usleep")
            builder.call(fn, [builder.trunc(args[0], ir.IntType(32))])
        return context.get_dummy_value()
    return types.void(types.int64), codegen


def control() -> np.ndarray:
    """A fresh control array: no round open, not stopped."""
    return np.zeros(CONTROL_SIZE, np.int64)


jit = nb.njit(cache=True)


@jit
def backoff(k):
    """The k-th wait of a member with nothing to do: spin, then yield, then nap.  Returns
    False once it has waited long enough to leave."""
    if k < SPINS:
        cpu_relax()
    elif k < SPINS + YIELDS:
        yield_core()
    elif k < SPINS + YIELDS + IDLE_NAPS:
        nap(NAP_US)
    else:
        return False
    return True


@jit
def open_round(Q, kind, count):
    """The driver opens a round of ``count`` tasks of ``kind`` (all the data they read written
    before); returns its number."""
    gen = (atomic_load(Q, WORD) >> TASK_BITS) + 1
    atomic_store(Q, DONE, 0)
    atomic_store(Q, KIND, kind)
    atomic_store(Q, WORD, (gen << TASK_BITS) | (count << END_SHIFT))
    return gen


@jit
def claim(Q, gen, from_end):
    """The next task of round ``gen`` from the front (the driver) or from the end (the others), or -1
    when none is left (or a later round is open).  With two threads each takes a contiguous run of
    tasks, as a static schedule would, and the neighbouring data stays in its own cache."""
    while True:
        v = atomic_load(Q, WORD)
        if (v >> TASK_BITS) != gen:
            return -1
        front = v & END_MASK
        end = (v >> END_SHIFT) & END_MASK
        if front >= end:
            return -1
        if from_end:
            if compare_and_swap(Q, WORD, v, v - (1 << END_SHIFT)):
                return end - 1
        elif compare_and_swap(Q, WORD, v, v + 1):
            return front


@jit
def finished(Q):
    """A claimed task is done (its writes made before)."""
    atomic_add(Q, DONE, 1)


@jit
def wait_round(Q, count):
    """The driver waits until every task of the open round is done (each one claimed: it only
    waits for work in progress)."""
    k = 0
    while atomic_load(Q, DONE) < count:
        if k < SPINS:
            cpu_relax()
        else:
            yield_core()
        k += 1


@jit
def next_round(Q, seen):
    """A member waits for a round after ``seen``; returns its number, or -1 when the driver has
    stopped the team or the member has been idle long enough to leave."""
    k = 0
    while True:
        if atomic_load(Q, STOP) != 0:
            return -1
        gen = atomic_load(Q, WORD) >> TASK_BITS
        if gen != seen:
            return gen
        if not backoff(k):
            return -1
        k += 1


@jit
def stop(Q):
    """The driver sends the members home."""
    atomic_store(Q, STOP, 1)

