"""Binomial statistics for success rates at the paper's sample sizes (15-25 trials per task)."""

from __future__ import annotations

import math
from statistics import NormalDist


# The two-sided 95 % normal quantile (scipy.stats.norm.ppf(0.975)); every interval of the project uses it.
Z95 = 1.959963984540054


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for k successes in n trials (95 % with the default z).

    Unlike the normal-approximation interval p +- z sqrt(p(1-p)/n), it stays inside [0, 1] and does
    not collapse to a point at 0/n or n/n, which matters at 15-25 trials (0/15 gives [0, 0.204]).
    The one implementation: ``experiments.stats.wilson`` adds the rate to it.

    Returns:
        (lo, hi); (0.0, 1.0) when n == 0 (no data, no information).

    Raises:
        ValueError: k outside [0, n], or n < 0.
    """
    if n < 0 or k < 0 or k > n:
        raise ValueError(f"wilson needs 0 <= k <= n, got k={k}, n={n}")
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    # At k = 0 and k = n one bound is exactly 0 or 1 (rounding would leave 1e-17).
    lo = 0.0 if k == 0 else max(0.0, c - h)
    hi = 1.0 if k == n else min(1.0, c + h)
    return (lo, hi)


def rate(k: int, n: int, z: float = Z95) -> dict:
    """{k, n, rate, lo, hi}: a success count with its Wilson interval (rate None when n == 0)."""
    lo, hi = wilson(k, n, z)
    return {"k": int(k), "n": int(n), "rate": (k / n) if n else None, "lo": lo, "hi": hi}


def two_proportion_test(k1: int, n1: int, k2: int, n2: int) -> tuple[float, float]:
    """Pooled two-sided z-test that two success rates differ: (z, p-value).

    Use it to compare two methods (or a method under two suites) on their own episodes; at the paper's
    sizes it is the normal approximation, rough below ~5 successes or failures per arm.
    """
    if min(n1, n2) < 1:
        raise ValueError("both arms need at least one trial")
    p1, p2 = k1 / n1, k2 / n2
    pooled = (k1 + k2) / (n1 + n2)
    se = math.sqrt(pooled * (1 - pooled) * (1 / n1 + 1 / n2))
    if se == 0:
        return (0.0, 1.0)
    z = (p1 - p2) / se
    return (z, 2 * (1 - NormalDist().cdf(abs(z))))


def power_two_proportions(p1: float, p2: float, n: int, alpha: float = 0.05) -> float:
    """Power of the two-sided pooled z-test to detect true rates p1 vs p2 with n trials per arm."""
    nd = NormalDist()
    za = nd.inv_cdf(1 - alpha / 2)
    pbar = (p1 + p2) / 2
    se0 = math.sqrt(2 * pbar * (1 - pbar) / n)
    se1 = math.sqrt((p1 * (1 - p1) + p2 * (1 - p2)) / n)
    d = abs(p1 - p2)
    return nd.cdf((d - za * se0) / se1) + nd.cdf((-d - za * se0) / se1)


def episodes_needed(p1: float, p2: float, power: float = 0.8, alpha: float = 0.05) -> int:
    """Trials per arm for the two-sided pooled z-test to detect p1 vs p2 with the given power."""
    if p1 == p2:
        raise ValueError("p1 and p2 must differ")
    nd = NormalDist()
    za, zb = nd.inv_cdf(1 - alpha / 2), nd.inv_cdf(power)
    pbar = (p1 + p2) / 2
    n = (za * math.sqrt(2 * pbar * (1 - pbar)) + zb * math.sqrt(p1 * (1 - p1) + p2 * (1 - p2))) ** 2 / (p1 - p2) ** 2
    return math.ceil(n)
