"""Counter-based random streams.

Every batch of work (a *task*) draws its random numbers from its own Philox-4x64 stream keyed by
``(seed, task_index)``. A task's numbers therefore depend only on the seed and the task's index, never
on which thread or machine ran it or in which order tasks finished, so a fixed-sample observation is
bit-identical however the tasks are scheduled, and it can be split across processes or machines.
"""

import numpy as np

_UINT64_MAX = 2**64 - 1


def stream(seed, task_index):
    """The random generator of task ``task_index`` of an observation with seed ``seed``.

    Both keys must be integers in [0, 2**64). Uniform draws come from ``Generator.random`` and lie in
    [0, 1).
    """
    for name, value in (("seed", seed), ("task_index", task_index)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value <= _UINT64_MAX:
            raise ValueError(f"{name} must be an integer in [0, 2**64), got {value!r}")
    return np.random.Generator(np.random.Philox(key=np.array([int(seed), int(task_index)], dtype=np.uint64)))
