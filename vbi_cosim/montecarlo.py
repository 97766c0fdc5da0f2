"""Monte Carlo over random roads: the statistics of many crossings (issue: the distribution
of the dynamic amplification and the probability of separation, by speed and road class).

This module holds what does not depend on how the crossings are run: each sample's seed,
the sample's scenario (the base scenario on an ISO 8608 road of a class, its phases from
that seed), the summary of a speed's samples and the stopping rule for a target width of
the separation probability's interval.  Everything is a pure function of the samples in
their index order, so any number of workers gives the same numbers.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from vbi_kernels.bridge.roughness import ISO8608, ISO8608_GD0
from vbi_kernels.common.errors import ParameterError, check_positive, check_whole

__all__ = ["sample_seed", "sample_scenario", "wilson_interval", "summarize", "samples_needed", "speed_summary",
           "Z_95", "QUANTILES"]

Z_95 = 1.959963984540054      # the two-sided 95 % normal quantile
QUANTILES = (5, 50, 95, 99)   # percent, of D_d and D_m


def sample_seed(seed: int, i: int) -> int:
    """The road seed of sample ``i`` (from 0) of a study seeded ``seed``: from the two alone
    (numpy's SeedSequence), so a sample's road does not depend on which worker runs it, nor
    on the speed or the other samples."""
    seed, i = check_whole("seed", seed, 0), check_whole("sample", i, 0)
    return int(np.random.SeedSequence([seed, i]).generate_state(1, dtype=np.uint32)[0])


def sample_scenario(base, road_class: str, seed: int, i: int):
    """``base`` (a Scenario) on an ISO 8608 road of ``road_class``, its phases from
    sample_seed(seed, i); the other ISO 8608 settings (band, waves, G_d(n0)) are the
    base's when it has such a road, else the defaults (and G_d(n0) of the class)."""
    road = str(road_class).strip().upper()
    if road not in ISO8608_GD0:
        raise ParameterError("road_class", road_class, f"must be one of {', '.join(ISO8608_GD0)}")
    rough = base.roughness
    kw = {}
    if isinstance(rough, ISO8608):
        kw = dict(n_min=rough.n_min, n_max=rough.n_max, n_waves=rough.n_waves)
        if rough.road_class.upper() == road:
            kw["Gd0"] = rough.Gd0
    road_seed = sample_seed(seed, i)
    return replace(base, roughness=ISO8608(road, road_seed, **kw),
                   meta={**base.meta, "road_class": road, "sample": i, "road_seed": road_seed})


def wilson_interval(k: int, n: int, z: float = Z_95) -> tuple:
    """The Wilson score interval (lo, hi) of a probability from k successes in n trials
    (n > 0): (p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n), p = k/n.  For k = 0
    the upper bound is z^2 / (n + z^2) (3.84 / (n + 3.84) at 95 %)."""
    n, k = check_whole("n", n, 1), check_whole("k", k, 0, n)
    z = check_positive("z", z)
    p, z2 = k / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return (0.0 if k == 0 else max(0.0, centre - half)), (1.0 if k == n else min(1.0, centre + half))


def summarize(values) -> dict:
    """mean, std (with n - 1), the QUANTILES (p5, p50, ...), the Monte Carlo standard error of
    the mean std / sqrt(n), and n, of a sample of numbers (NaN ones, failed runs, left out)."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        return {"n": 0, "mean": None, "std": None, "se": None, **{f"p{q}": None for q in QUANTILES}}
    std = float(x.std(ddof=1)) if n > 1 else 0.0
    return {"n": n, "mean": float(x.mean()), "std": std, "se": std / math.sqrt(n) if n > 1 else None,
            **{f"p{q}": float(np.percentile(x, q)) for q in QUANTILES}}


def samples_needed(separated, target_width: float, n_min: int = 10, z: float = Z_95):
    """The first sample count n >= n_min (samples in index order) whose Wilson interval of the
    separation probability is at most ``target_width`` wide, or None if none is: the later
    samples are then dropped, so the result is the same whoever ran them."""
    target_width = check_positive("target_ci", target_width)
    n_min = check_whole("n_min", n_min, 1)
    k = 0
    for n, hit in enumerate(separated, start=1):
        k += bool(hit)
        if n >= n_min:
            lo, hi = wilson_interval(k, n, z)
            if hi - lo <= target_width:
                return n
    return None


def speed_summary(rows, z: float = Z_95) -> dict:
    """One speed's statistics from its sample rows (each with Dd, Dm, n_separations and the
    largest impact force max_impact_force, N; in index order): D_d and D_m (summarize), the
    separation probability with its Wilson interval, and the largest impact force."""
    n = len(rows)
    separated = sum(1 for r in rows if r.get("n_separations"))
    forces = [r["max_impact_force"] for r in rows if r.get("max_impact_force") is not None]
    lo, hi = wilson_interval(separated, n, z) if n else (None, None)
    return {"n": n, "Dd": summarize([r.get("Dd") for r in rows]), "Dm": summarize([r.get("Dm") for r in rows]),
            "p_separation": separated / n if n else None, "p_separation_ci": [lo, hi],
            "p_separation_se": math.sqrt(separated / n * (1 - separated / n) / n) if n else None,
            "max_impact_force": max(forces) if forces else None}
