"""One compute thread per process, for torch and for numpy's BLAS alike.

Every process of a run (the learner, each rollout worker, the validation process) steps small
networks on the shared 2 cores. ``torch.set_num_threads(1)`` covers torch's pool only; numpy's
OpenBLAS keeps one thread per core, and the frozen skills' numpy forward pass
(``GreedySkillsNumpy``, three robots' images: a (3·15·15)x9 by 9x16 product and larger) crosses
OpenBLAS's threading threshold, where its threads spin against the other processes: measured here
with a run beside it, 4.4 ms a call with two threads against 0.6 ms with one, and a stage-2 run
three to four times slower than alone (``python benchmarks/blas_threads.py``).
"""

from __future__ import annotations


def one_thread() -> None:
    """Limit this process to one torch thread and one thread in every BLAS/OpenMP pool that
    threadpoolctl finds (numpy's OpenBLAS, torch's OpenMP). The skills' actions can differ from
    the threaded ones in the last bits (measured: identical for three robots' images, 6e-8 for
    five), as between any two BLAS builds."""
    import torch
    from threadpoolctl import threadpool_limits

    torch.set_num_threads(1)
    threadpool_limits(limits=1)


def beside(here, there):
    """``(here(), there())``, with ``there`` (a picklable callable, e.g. a ``functools.partial`` of a
    module-level function) in a second, spawned, one-thread process while this one runs ``here``,
    so that a final evaluation does not leave the second core idle; on one core, one after the other."""
    import os

    if (os.cpu_count() or 1) < 2:
        return here(), there()
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"), initializer=one_thread) as pool:
        future = pool.submit(there)
        return here(), future.result()
