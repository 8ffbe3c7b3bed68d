"""Compiled kernels: numba's ``njit`` with the options every kernel of the tracer is compiled with.

``nogil=True`` lets the session's worker threads run kernels side by side; ``cache=True`` keeps the
machine code on disk, so only the first run on a machine pays the compile time.
"""

import numba


def kernel(function=None, **options):
    """Decorate ``function`` as a compiled kernel: ``numba.njit(nogil=True, cache=True, **options)``.

    Usable bare (``@kernel``) or with numba options (``@kernel(parallel=True)``).
    """
    options = {"nogil": True, "cache": True, **options}
    if function is None:
        return lambda f: numba.njit(**options)(f)
    return numba.njit(**options)(function)
