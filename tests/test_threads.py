"""gfid_moo's thread pools: results in order, and a map from inside a worker runs there instead of waiting."""
import threading
import time

from gfid_moo.threads import thread_map


def test_thread_map_keeps_the_order_of_the_items():
    assert list(thread_map(lambda x: x * x, range(50), 2)) == [x * x for x in range(50)]
    assert list(thread_map(lambda x: x + 1, [3, 1], 1)) == [4, 2]


def test_a_map_inside_a_worker_finishes():
    done = []

    def outer(i):
        return sum(thread_map(lambda j: i * j, range(5), 2))

    runner = threading.Thread(target=lambda: done.append(list(thread_map(outer, range(6), 2))), daemon=True)
    runner.start()
    runner.join(timeout=30)
    assert done == [[10 * i for i in range(6)]]


def test_a_forked_process_maps_on_a_pool_of_its_own():
    import multiprocessing

    list(thread_map(time.sleep, [0.05] * 4, 2))  # the parent's pool has both its threads, idle, at the fork
    with multiprocessing.get_context("fork").Pool(1) as pool:
        result = pool.apply_async(_squares_in_threads, (4,))
        assert result.get(timeout=30) == [0, 1, 4, 9]


def _squares_in_threads(n):
    return list(thread_map(lambda x: x * x, range(n), 2))
