"""Vector arithmetic on batches of 3-vectors stored as (3, m) columns (m rays, points or directions)."""

import numpy as np


def dot(a, b):
    """Per-column dot product of (3, m) arrays (or a (3, 1) column against (3, m)): (m,)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def angle_between(a, b):
    """Angle (rad) between unit vectors (3, m) (or (3, 1)), accurate at 0 and pi: 2 asin(|a - b| / 2)."""
    d = a - b
    return 2.0 * np.arcsin(np.minimum(0.5 * np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]), 1.0))
