"""Checks of API arguments by type and range: a wrong type or value raises ValueError naming the
parameter, never a silent conversion (``int(2.7)`` would be 2, ``float("1")`` 1.0, ``int(True)`` 1).
"""

import numbers

import numpy as np


def integer(name, value, minimum=None):
    """``value`` as an int: a Python or numpy integer (not a bool, a float or a string), >= ``minimum``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r} ({type(value).__name__})")
    value = int(value)
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return value


def real(name, value, unit=""):
    """``value`` as a finite float: a Python or numpy real number (not a bool or a string)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a number{' in ' + unit if unit else ''}, got {value!r} "
                         f"({type(value).__name__})")
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def positive(name, value, unit="m"):
    """``value`` as a finite float > 0 (a length in m unless ``unit`` says otherwise), checked by :func:`real`."""
    value = real(name, value, unit)
    if value <= 0:
        raise ValueError(f"{name} must be finite and > 0 {unit}, got {value!r}")
    return value
