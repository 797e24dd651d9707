"""Consecutive pieces of a long input computed several at a time, in order.

A long motion is read and computed in pieces (a few thousand samples each) so that memory does
not grow with its length; :func:`ahead` computes the next pieces in threads (the compiled
kernels release the GIL) while the caller consumes the earlier ones, in their order.
"""
from __future__ import annotations

import os


def workers():
    """Threads for computing pieces at once: the CPUs this process may use (at most 4)."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:              # pragma: no cover - not on Linux
        n = os.cpu_count() or 1
    return max(1, min(n, 4))


def ahead(items, fn, n=None):
    """(item, result) for the items in order, ``fn(item)`` computed in ``n`` threads (default
    :func:`workers`), at most n + 1 items ahead of the consumer; ``result()`` returns fn's
    value or raises its exception; an exception of ``items`` itself is raised after the items
    before it.  With one thread fn runs in the caller's, lazily."""
    n = workers() if n is None else n
    if n <= 1:
        for item in items:
            yield item, (lambda item=item: fn(item))
        return
    from collections import deque
    from concurrent.futures import ThreadPoolExecutor
    it, error = iter(items), None
    with ThreadPoolExecutor(max_workers=n, thread_name_prefix="pp3rss-piece") as pool:
        pending = deque()
        try:
            while True:
                try:
                    item = next(it)
                except StopIteration:
                    break
                except Exception as exc:    # the items before it are given first
                    error = exc
                    break
                pending.append((item, pool.submit(fn, item)))
                if len(pending) > n:
                    item, fut = pending.popleft()
                    yield item, fut.result
            while pending:
                item, fut = pending.popleft()
                yield item, fut.result
        finally:
            for _, fut in pending:
                fut.cancel()
    if error is not None:
        raise error
