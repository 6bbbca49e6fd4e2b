"""A tick counter for Numba kernels: how long each thread's block of a force pass takes.

The force pass balances its blocks on measured time
(:func:`soilbin.dem.kernels_cpu.force_blocks`): an estimate of the work from contact
counts left one of two threads idle for 10-18 % of the pass on the settling bed
(2026-12-21), since it misses the walls' and the late particles' cost and how the memory
behaves. Timing changes only the schedule, never the result.

On x86 ``llvm.readcyclecounter`` reads the time-stamp counter: wall-clock ticks at a
constant rate (kept by the hypervisor on a VM), including any time the thread was
descheduled. Elsewhere the counter is 0 and the balancing falls back to the estimate:
on AArch64 and RISC-V the same intrinsic reads a cycle register that Linux forbids to
user programs (the process would die of SIGILL).
"""

import platform

from llvmlite import ir

import soilbin.numba_setup  # noqa: F401  (threading layer and cache before numba)

from numba.core import cgutils, types  # noqa: E402  isort: skip
from numba.extending import intrinsic  # noqa: E402  isort: skip

HAS_TICKS = platform.machine().lower() in ("x86_64", "amd64", "i386", "i686", "x86")
"""Whether :func:`tick_counter` reads a real counter on this machine."""


@intrinsic
def tick_counter(typingctx):
    """The time-stamp counter [ticks, uint64] on x86; 0 elsewhere (:data:`HAS_TICKS`)."""
    signature = types.uint64()

    def codegen(context, builder, sig, args):
        if not HAS_TICKS:
            return ir.Constant(ir.IntType(64), 0)
        function = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.IntType(64), []), "llvm.readcyclecounter")
        return builder.call(function, [])

    return signature, codegen
