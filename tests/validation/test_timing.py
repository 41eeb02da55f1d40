"""``validation.timing``: what the benchmarks' cold and warm figures are."""

import time

from validation.timing import best_warm_time, cold_and_warm


def _counter(first_s: float):
    calls = []

    def fn():
        calls.append(None)
        if len(calls) == 1:
            time.sleep(first_s)  # the first call stands for compilation
        return len(calls)

    return fn, calls


def test_cold_is_the_first_call_and_warm_the_best_of_the_calls_after_it():
    fn, calls = _counter(0.05)
    cold, warm, out = cold_and_warm(fn, 3)
    assert len(calls) == 4 and out == 4  # one cold call, three warm ones; the last result
    assert cold >= 0.05 > warm  # the sleeping call is not among the warm ones
    fn, calls = _counter(0.05)
    assert best_warm_time(fn, 2) < 0.05 and len(calls) == 3  # the warm-up is not counted
