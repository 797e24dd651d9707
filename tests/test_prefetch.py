"""pipeline._prefetch: the reader thread ends whenever its consumer goes away (issue 21, item 8).

The hard case is a consumer that stops while the queue is exactly full and the producer is
about to put its end marker (or the iterable's exception): that put must not block forever.
"""
import threading
import time

import pytest

from pp3rss.pipeline import _prefetch

DEPTH = 3


def _items(last, fail):
    """DEPTH + 1 items, then ``last`` is set (the producer has put every item and is about to
    put the end marker, or the exception when ``fail``)."""
    for i in range(DEPTH + 1):
        yield i
    last.set()
    if fail:
        raise ValueError("bad piece")


def _wait_for_no_new_threads(before, timeout=5.0):
    """The threads alive now that were not alive in ``before``, after waiting up to
    ``timeout`` s for them to end."""
    deadline = time.monotonic() + timeout
    while True:
        new = [t for t in threading.enumerate() if t not in before]
        if not new or time.monotonic() > deadline:
            return new
        time.sleep(0.02)


@pytest.mark.parametrize("fail", [False, True], ids=["end marker", "exception"])
def test_consumer_breaking_with_the_queue_full_leaves_no_thread(fail):
    """Take one item, wait until the producer has filled the queue with the other DEPTH items
    and reached its last put, then break: 100 times, and no thread of them is left."""
    before = set(threading.enumerate())
    count = threading.active_count()
    for _ in range(100):
        last = threading.Event()
        gen = _prefetch(_items(last, fail), depth=DEPTH)
        assert next(gen) == 0
        assert last.wait(5.0)
        time.sleep(0.002)               # the producer is now in its put to the full queue
        gen.close()                     # what `break` out of a for loop does
    assert _wait_for_no_new_threads(before) == []
    assert threading.active_count() == count


def test_items_and_errors_still_arrive_in_order():
    assert list(_prefetch(iter(range(50)), depth=2)) == list(range(50))
    last = threading.Event()
    got = []
    with pytest.raises(ValueError, match="bad piece"):
        for x in _prefetch(_items(last, True), depth=DEPTH):
            got.append(x)
    assert got == list(range(DEPTH + 1))
