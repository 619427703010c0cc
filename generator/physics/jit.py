"""Compile options shared by the per-step kernels."""

from __future__ import annotations

import numba.core.cpu

# The kernels run at every step and take many arrays; under numba's reference counting
# (NRT) each call costs an atomic incref/decref per array argument, which perf showed as the
# hottest instructions of the step. None of them allocates, so they are compiled without it
# where numba offers the (internal) ``_nrt`` option; without the option they are only slower.
NO_REFCOUNT = {"_nrt": False} if hasattr(numba.core.cpu.CPUTargetOptions, "_nrt") else {}
