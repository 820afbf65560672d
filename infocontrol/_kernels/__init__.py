"""All numba kernels of infocontrol live in this subpackage, one module per family.

Kernels are private: they never validate (the public wrappers do, before calling), take few
arguments, contiguous int64/float64 arrays, and own no randomness. The one place for numba flags
is ``JIT`` below.
"""

# No fastmath: the 0*log(0) guards and the inf/nan checks need IEEE semantics.
# cache=True keeps the compiled kernels across processes (workers of a pool, repeated runs).
JIT = dict(cache=True, nogil=True)

# Entry points that Python calls once per environment step for a few microseconds of work keep
# the GIL: releasing and taking it back costs more than threads could gain there.
JIT_STEP = dict(cache=True)
