"""The in-place road-order sorts against numpy's stable argsort: (key, index) order."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from comms.order import COUNT_MAX, count_places, insertion_sort, merge_sort, sort_all, sort_order


def stable(order, m, key):
    head = order[:m]
    return head[np.lexsort((head, key[head]))]


cases = st.tuples(st.integers(0, 300), st.integers(0, 5), st.integers(1, 50), st.integers(0, 2**32 - 1))


@settings(max_examples=150, deadline=None)
@given(cases)
def test_the_sorts_give_the_stable_order_of_the_prefix_and_leave_the_rest(case):
    m, extra, distinct, seed = case
    rng = np.random.default_rng(seed)
    key = rng.integers(0, distinct, m + extra).astype(float)  # many ties
    key[rng.random(key.size) < 0.1] = -np.inf  # vehicles off the road
    order = rng.permutation(m + extra)
    want = stable(order, m, key)
    for sort in (lambda o: merge_sort(o, m, key, np.full(m + extra, -7)),
                 lambda o: insertion_sort(o, m, key, 10**9),
                 lambda o: sort_order(o, m, key, np.empty(m + extra, np.int64), 0)):  # 0 moves: the fresh sort
        o = order.copy()
        sort(o)
        np.testing.assert_array_equal(o[:m], want)
        np.testing.assert_array_equal(o[m:], order[m:])


def test_insertion_gives_up_past_its_moves_with_a_permutation_left():
    key = np.arange(10.0)[::-1].copy()
    order = np.arange(10)
    assert not insertion_sort(order, 10, key, 5)
    assert sorted(order) == list(range(10))
    assert insertion_sort(np.arange(10), 10, np.arange(10.0), 0)  # sorted already: no move


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2 * COUNT_MAX), st.integers(1, 50), st.integers(0, 3), st.integers(0, 2**32 - 1))
def test_every_index_sorted_anew_or_from_last_order_gives_the_stable_order(n, distinct, moved, seed):
    """``sort_all`` (which counts the neighbours out of order, then sorts by counting places or
    by insertion, or not at all) and ``count_places``: numpy's stable order of all n keys,
    from a last order sorted already, with ``moved`` indices out of place, or shuffled (3)."""
    rng = np.random.default_rng(seed)
    key = rng.integers(0, distinct, n).astype(float)  # many ties
    key[rng.random(n) < 0.1] = -np.inf  # vehicles off the road
    want = np.lexsort((np.arange(n), key))
    last = want.copy() if moved < 3 else rng.permutation(n)
    for _ in range(moved if moved < 3 else 0):
        if n:
            a, b = rng.integers(0, n, 2)
            last[[a, b]] = last[[b, a]]
    for sort in (lambda o: sort_all(o, key, np.full(n, -7), 8 * n), lambda o: count_places(o, key)):
        o = last.copy()
        sort(o)
        np.testing.assert_array_equal(o, want)
