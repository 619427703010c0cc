"""Compile options shared by the per-step kernels."""

from __future__ import annotations

import numba.core.cpu

# The kernels run at every step and take many arrays; under numba's reference counting
# (NRT) each call costs an atomic incref/decref per array argument, which perf showed as the
# hottest instructions of the step. None of them allocates, so they are compiled without it
# where numba offers the (internal) ``_nrt`` option; without the option they are only slower.
NO_REFCOUNT = {"_nrt": False} if hasattr(numba.core.cpu.CPUTargetOptions, "_nrt") else {}

# The helpers a kernel calls at every step (contacts, ball states, race heights, the small
# products and solve) are inlined into it by numba (IR inlining): a call between compiled
# functions is not inlined by LLVM and passes every array as a struct of pointers, shape and
# strides, about 25 ns a call: a sixth of the Newmark step's time on the benchmark rig, a quarter
# on a corpus run with race roughness (one call per ball per step; session 18). Inlined code takes
# the caller's fastmath flags, so results move in the last bits only. (The defect drops, reached
# by one ball a step at most, stay calls: inlining them too cost compile time for no speed.)
INLINE = {"inline": "always"}
