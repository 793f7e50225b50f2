"""The one numba decorator every kernel uses, so compile options live in one place."""

from numba import njit

# error_model='numpy': no Python-style zero-division checks in the hot loops (the wrapper
# validates inputs). Of the fastmath flags only 'contract': a * b + c may become one fused
# multiply-add, rounded once (as accurate or more), which made both models 20-25 % faster.
# The other flags reorder sums or assume no NaN/inf, and divergence detection needs IEEE.
# Numba's cache key does not include these flags: after changing them, delete the cache.
FASTMATH_FLAGS = {'contract'}


def kernel(func=None, *, inline='never'):
    """
    Compile func as a cached, GIL-free numba kernel.

    inline='always' inlines a helper into its callers at numba IR level: a call between
    jitted functions passes every array with reference counting, which measured about 60 ns
    a step for one helper with eight array arguments.
    """
    def wrap(f):
        return njit(cache=True, nogil=True, error_model='numpy', fastmath=FASTMATH_FLAGS,
                    inline=inline)(f)
    return wrap(func) if func is not None else wrap
