"""Wilson intervals against values computed independently, and the two-proportion helpers."""

import math

import numpy as np
import pytest

from policy.eval.stats import episodes_needed, power_two_proportions, rate, two_proportion_test, wilson

Z = 1.96


def wilson_by_roots(k, n, z=Z):
    """The Wilson bounds as the roots in p of (k/n - p)^2 = z^2 p (1 - p) / n (a quadratic), i.e.
    where the score test stops rejecting; computed with numpy.roots, not the closed form."""
    ph = k / n
    a, b, c = 1 + z * z / n, -(2 * ph + z * z / n), ph * ph
    r = np.sort(np.real(np.roots([a, b, c])))
    return max(0.0, r[0]), min(1.0, r[-1])


@pytest.mark.parametrize("k,n,expect", [
    # Hand values: 0/n -> [0, z^2/(n+z^2)]; n/n -> [n/(n+z^2), 1].
    (0, 15, (0.0, 3.8416 / 18.8416)),
    (15, 15, (15 / 18.8416, 1.0)),
    (1, 1, (1 / 4.8416, 1.0)),
    # 13/25: centre (0.52 + 0.076832) / 1.153664 = 0.517335, half 1.96/1.153664 * sqrt(0.009984 + 0.00153664)
    (13, 25, (0.334982, 0.699690)),
])
def test_wilson_known_values(k, n, expect):
    # The hand values are for z = 1.96; the default is the exact quantile (test_wilson_default_z).
    lo, hi = wilson(k, n, z=Z)
    assert lo == pytest.approx(expect[0], abs=2e-6)
    assert hi == pytest.approx(expect[1], abs=2e-6)
    rlo, rhi = wilson_by_roots(k, n)
    assert lo == pytest.approx(rlo, abs=1e-9) and hi == pytest.approx(rhi, abs=1e-9)


def test_wilson_default_z_is_the_exact_95_quantile_and_experiments_use_the_same_interval():
    from statistics import NormalDist

    from experiments import stats as xstats
    from policy.eval.stats import Z95
    assert Z95 == pytest.approx(NormalDist().inv_cdf(0.975), abs=1e-15)
    for k, n in ((0, 15), (13, 25), (25, 25)):
        assert wilson(k, n) == wilson(k, n, z=Z95) == xstats.wilson(k, n)[1:]
        assert wilson(k, n) != wilson(k, n, z=1.96)


def test_wilson_extremes_are_exact_and_intervals_nest():
    assert wilson(0, 15)[0] == 0.0 and wilson(15, 15)[1] == 1.0
    # More trials at the same rate: a narrower interval that still contains the rate.
    w10, w100 = wilson(5, 10), wilson(50, 100)
    assert w10[0] < w100[0] < 0.5 < w100[1] < w10[1]
    # A wider z gives a wider interval.
    assert wilson(13, 25, z=2.576)[0] < wilson(13, 25)[0]
    assert wilson(0, 0) == (0.0, 1.0)


@pytest.mark.parametrize("k,n", [(-1, 5), (6, 5), (1, -1)])
def test_wilson_rejects_impossible_counts(k, n):
    with pytest.raises(ValueError, match="0 <= k <= n"):
        wilson(k, n)


def test_rate_dict():
    r = rate(13, 25)
    assert (r["k"], r["n"], r["rate"]) == (13, 25, 0.52)
    assert (r["lo"], r["hi"]) == wilson(13, 25)


def test_two_proportion_helpers_match_closed_forms():
    # 10/25 vs 15/25: pooled p 0.5, se sqrt(0.25 * 2/25) = 0.141421, z = -0.2/0.141421 = -1.41421.
    z, p = two_proportion_test(10, 25, 15, 25)
    assert z == pytest.approx(-math.sqrt(2), rel=1e-9)
    assert p == pytest.approx(math.erfc(math.sqrt(2) / math.sqrt(2)), rel=1e-9)
    # Fleiss' sample size without continuity correction, 50 % vs 70 %, alpha 0.05, power 0.8: 93 per arm.
    assert episodes_needed(0.5, 0.7) == 93
    # Power at the paper's 25 trials is about 0.30, at 93 about 0.80.
    assert power_two_proportions(0.5, 0.7, 25) == pytest.approx(0.299, abs=0.002)
    assert power_two_proportions(0.5, 0.7, 93) == pytest.approx(0.80, abs=0.005)
