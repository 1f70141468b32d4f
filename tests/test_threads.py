"""gfid_moo's thread pools: results in order, and a map from inside a worker runs there instead of waiting."""
import threading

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
