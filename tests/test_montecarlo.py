"""The Monte Carlo statistics (vbi_cosim.montecarlo): seeds that depend on the study's seed
and the sample index alone, the Wilson interval against its closed form and its coverage
of a known probability, the standard error's 1/sqrt(N), the stopping rule's independence
of later samples, and a smooth road at low speed: no separation, the 3.84 / (N + 3.84) bound."""
from __future__ import annotations

import math

import numpy as np
import pytest

from master.scenario import paper_scenario
from master.solver import solve
from vbi_cosim.montecarlo import (Z_95, sample_scenario, sample_seed, samples_needed, speed_summary, summarize,
                                  wilson_interval)
from vbi_kernels.bridge.roughness import ISO8608
from vbi_kernels.common.errors import ParameterError
from vbi_kernels.vehicle.tyre import Tyre


def test_a_samples_seed_depends_on_the_studys_seed_and_its_index_alone():
    seeds = [sample_seed(7, i) for i in range(50)]
    assert seeds == [sample_seed(7, i) for i in range(50)] and len(set(seeds)) == 50
    assert [sample_seed(7, i) for i in reversed(range(50))] == seeds[::-1]       # any order of the workers
    assert sample_seed(8, 0) != seeds[0]
    base = paper_scenario(0.3)
    a, b = sample_scenario(base, "c", 7, 3), sample_scenario(base, "C", 7, 4)
    x = np.linspace(0.0, 25.0, 11)
    assert a.roughness.road_class == "C" and a.meta["sample"] == 3 and a.meta["road_seed"] == seeds[3]
    np.testing.assert_array_equal(a.roughness(x)[0], sample_scenario(base, "C", 7, 3).roughness(x)[0])
    assert not np.array_equal(a.roughness(x)[0], b.roughness(x)[0])
    with pytest.raises(ParameterError, match="road_class = 'J'"):
        sample_scenario(base, "J", 7, 0)


def test_the_wilson_interval_is_its_closed_form():
    lo, hi = wilson_interval(8, 10)
    assert (lo, hi) == (pytest.approx(0.4902, abs=1e-4), pytest.approx(0.9433, abs=1e-4))   # p = 0.8, n = 10
    for n in (1, 10, 100, 1000):
        assert wilson_interval(0, n) == (0.0, pytest.approx(Z_95 ** 2 / (n + Z_95 ** 2), rel=1e-12))
        assert wilson_interval(0, n)[1] == pytest.approx(3.8415 / (n + 3.8415), rel=1e-4)
        for k in (1, n // 3, n):
            a, b = wilson_interval(k, n), wilson_interval(n - k, n)
            assert a[0] == pytest.approx(1 - b[1], abs=1e-12) and a[1] == pytest.approx(1 - b[0], abs=1e-12)


@pytest.mark.parametrize("p", [0.02, 0.1, 0.5])
def test_the_wilson_interval_covers_a_known_probability(p):
    """Synthetic Bernoulli trials of a known p: the 95 % interval holds it in 93-97 % of
    4000 studies of 200 samples (Wilson's near-nominal coverage)."""
    rng = np.random.default_rng(11)
    k = rng.binomial(200, p, size=4000)
    covered = np.mean([lo <= p <= hi for lo, hi in (wilson_interval(int(x), 200) for x in k)])
    assert 0.93 <= covered <= 0.97, covered


def test_the_standard_error_shrinks_as_one_over_root_n():
    rng = np.random.default_rng(3)
    sizes = np.array([100, 400, 1600, 6400])
    se = [summarize(1.3 + 0.05 * rng.standard_normal(n))["se"] for n in sizes]
    slope = np.polyfit(np.log(sizes), np.log(se), 1)[0]
    assert slope == pytest.approx(-0.5, abs=0.1)
    s = summarize([1.0, 2.0, np.nan, 3.0])          # a failed run (NaN) is left out
    assert s["n"] == 3 and s["mean"] == 2.0 and s["p50"] == 2.0 and s["se"] == pytest.approx(1 / math.sqrt(3))


def test_the_stopping_rule_does_not_look_past_the_count_it_returns():
    rng = np.random.default_rng(5)
    hits = list(rng.random(2000) < 0.2)
    n = samples_needed(hits, 0.1)
    lo, hi = wilson_interval(sum(hits[:n]), n)
    assert hi - lo <= 0.1 and wilson_interval(sum(hits[:n - 1]), n - 1)[1] - wilson_interval(sum(hits[:n - 1]), n - 1)[0] > 0.1
    assert samples_needed(hits[:n] + [not h for h in hits[n:]], 0.1) == n      # later samples change nothing
    assert samples_needed(hits[:20], 0.01) is None


def test_a_smooth_road_at_low_speed_never_separates():
    """Class A (the smoothest; waves 1 to 20 m) at alpha = 0.1 (28 m/s) on a tyre, five roads:
    p = 0 with its Wilson upper bound z^2 / (N + z^2) (3.84 / (N + 3.84)), D_d near 1, no
    warning about the road."""
    base = paper_scenario(0.1, recontact="no-impact").with_(
        contact="compliant", tyre=Tyre("linear", 2e6, 1e3), roughness=ISO8608("A", 0, n_min=0.05, n_max=1.0,
                                                                               n_waves=200))
    rows = []
    for i in range(5):
        r = solve(sample_scenario(base, "A", 2026, i))
        assert not [w for w in r.extra["warnings"] if "wavelength" in w]
        rows.append(dict(Dd=r.Dd, Dm=r.Dm, n_separations=len(r.separations),
                         max_impact_force=max((imp["p_im"] for imp in r.impacts), default=None)))
    stats = speed_summary(rows)
    assert stats["n"] == 5 and stats["p_separation"] == 0.0
    assert stats["p_separation_ci"] == [0.0, pytest.approx(Z_95 ** 2 / (5 + Z_95 ** 2), rel=1e-12)]
    assert 1.0 < stats["Dd"]["p5"] <= stats["Dd"]["p50"] <= stats["Dd"]["p95"] < 1.3 and stats["max_impact_force"] is None
    assert len({row["Dd"] for row in rows}) == 5          # five different roads
