"""The one numba decorator every kernel uses, so compile options live in one place."""

from numba import njit

# error_model='numpy': no Python-style zero-division checks in the hot loops (the wrapper
# validates inputs). No fastmath: it measured slower here, and NaN detection needs IEEE.
FASTMATH_FLAGS = False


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
