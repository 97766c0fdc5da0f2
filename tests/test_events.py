"""events.locate, the one event-location routine of both solvers, on functions with known roots."""
import math

import pytest

from master.events import EVENT_START, locate

H = 1e-3


def test_a_single_crossing_is_found_to_the_tolerance():
    root = 0.3712345 * H
    s = locate(lambda t: math.cos(t / H) - math.cos(root / H), H, xtol=1e-12 * H)
    assert abs(s - root) < 1e-12 * H


def test_the_first_of_several_crossings_is_found():
    """A contact force that dips below zero and comes back, then falls for good: the event
    is the first crossing (0.2 h), not a later one that Brent's method on the whole
    step finds."""
    first, back, last = 0.2 * H, 0.3 * H, 0.9 * H
    calls = []

    def value(t):
        calls.append(t)
        return (t - first) * (t - back) * (t - last) * -1.0 / H**3

    assert value(H) < 0 < value(EVENT_START * H)
    s = locate(value, H, xtol=1e-12 * H)
    assert abs(s - first) < 1e-12 * H
    assert len(calls) < 60


def test_a_graze_at_the_start_returns_the_bracket_start():
    """Already <= 0 just after the start (the contact force jumped below zero in the step's
    first instant): the event is at the bracket's start, not anywhere later."""
    s = locate(lambda t: -1.0 if t > 0 else 1.0, H, xtol=1e-12 * H)
    assert s == EVENT_START * H


@pytest.mark.parametrize("root", [0.999 * H, H])
def test_a_crossing_at_the_end_of_the_step(root):
    s = locate(lambda t: root - t, H, xtol=1e-13 * H)
    assert abs(s - root) <= 1e-13 * H
