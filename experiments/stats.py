"""Intervals and tests for success rates: Wilson intervals, the two-proportion test, a bootstrap over
seeds and episodes, and Holm's correction for a family of comparisons.

Pure functions of counts or 0/1 arrays (numpy, the standard library and the evaluator's Wilson interval,
`policy.eval.stats`), so a write-up's claims ("A beats B") can be checked against them alone.
"""

from __future__ import annotations

import math

import numpy as np

from policy.eval.stats import Z95
from policy.eval.stats import wilson as _wilson


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float, float]:
    """Rate k/n and its Wilson score interval (lo, hi) (`policy.eval.stats.wilson`); (nan, 0, 1) for n = 0."""
    if n <= 0:
        return math.nan, 0.0, 1.0
    lo, hi = _wilson(k, n, z)
    return k / n, lo, hi


def _norm_sf(x: float) -> float:
    return 0.5 * math.erfc(x / math.sqrt(2))


def two_proportion_test(k1: int, n1: int, k2: int, n2: int) -> tuple[float, float]:
    """Pooled two-sided z test of p1 = p2. Returns (z, p value); p = 1 where both rates are 0 or 1
    (no evidence of a difference), nan where a side has no episodes."""
    if n1 <= 0 or n2 <= 0:
        return math.nan, math.nan
    p = (k1 + k2) / (n1 + n2)
    se = math.sqrt(p * (1 - p) * (1 / n1 + 1 / n2))
    if se == 0:
        return 0.0, 1.0
    z = (k1 / n1 - k2 / n2) / se
    return z, 2 * _norm_sf(abs(z))


def _rate_of_groups(groups: list[np.ndarray], rng: np.random.Generator, n_boot: int) -> np.ndarray:
    """Bootstrap replicates of the mean outcome: resample seeds (groups), then episodes within each."""
    groups = [np.asarray(g, float) for g in groups if len(g)]
    out = np.empty(n_boot)
    for b in range(n_boot):
        pick = rng.integers(0, len(groups), len(groups)) if len(groups) > 1 else [0]
        vals = [groups[i][rng.integers(0, len(groups[i]), len(groups[i]))] for i in pick]
        out[b] = np.concatenate(vals).mean()
    return out


def bootstrap_diff(a: list[np.ndarray], b: list[np.ndarray], n_boot: int = 2000, seed: int = 0) -> dict:
    """Difference of success rates mean(a) - mean(b) with a hierarchical bootstrap.

    Args:
        a, b: one 0/1 array of episode outcomes per training seed (the groups resampled first).
    Returns:
        {"diff", "lo", "hi" (95 % percentile interval), "p" (two-sided: twice the smaller share of
        replicates on either side of 0)}.
    """
    if not any(len(g) for g in a) or not any(len(g) for g in b):
        return {"diff": math.nan, "lo": math.nan, "hi": math.nan, "p": math.nan}
    rng = np.random.default_rng(seed)
    ra, rb = _rate_of_groups(a, rng, n_boot), _rate_of_groups(b, rng, n_boot)
    d = ra - rb
    diff = float(np.concatenate([np.asarray(g, float) for g in a]).mean()
                 - np.concatenate([np.asarray(g, float) for g in b]).mean())
    lo, hi = np.percentile(d, [2.5, 97.5])
    p = min(1.0, 2 * min(np.mean(d <= 0), np.mean(d >= 0)))
    return {"diff": diff, "lo": float(lo), "hi": float(hi), "p": float(p)}


def holm(pvalues: list[float], alpha: float = 0.05) -> list[bool]:
    """Holm-Bonferroni: which of a family of tests reject at family-wise level alpha (nan never does)."""
    order = sorted((p, i) for i, p in enumerate(pvalues) if not math.isnan(p))
    reject = [False] * len(pvalues)
    m = len(order)
    for rank, (p, i) in enumerate(order):
        if p > alpha / (m - rank):
            break
        reject[i] = True
    return reject


def mcnemar_exact(b: int, c: int) -> float:
    """Exact two-sided McNemar test on paired outcomes (the same episodes scored twice, e.g. aligned
    and succeeded): b and c are the two kinds of discordant episodes. p = 1 when there are none."""
    n = b + c
    if n == 0:
        return 1.0
    k = min(b, c)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n
    return min(1.0, 2 * tail)


def fisher_exact(k1: int, n1: int, k2: int, n2: int) -> float:
    """Two-sided Fisher exact test of p1 = p2 (conditional on the total successes): the sum of the
    hypergeometric probabilities of the tables no more likely than the observed one. nan if a side is empty."""
    if n1 <= 0 or n2 <= 0:
        return math.nan
    k, n = k1 + k2, n1 + n2
    lo, hi = max(0, k - n2), min(k, n1)
    denom = math.comb(n, k)
    probs = {x: math.comb(n1, x) * math.comb(n2, k - x) / denom for x in range(lo, hi + 1)}
    obs = probs[k1]
    return min(1.0, sum(p for p in probs.values() if p <= obs * (1 + 1e-9)))


def permutation_diff(strata: list[tuple[np.ndarray, np.ndarray]], n_perm: int = 2000, seed: int = 0) -> dict:
    """Stratified permutation test of the mean over all columns of rate(a) - rate(b).

    Args:
        strata: one (a, b) pair per stratum (a task under a suite): 0/1 arrays (episodes, columns)
            of the two methods; an episode's columns (A and I) move together.
    Returns: {"diff", "p"}; p = (1 + permutations at least as extreme) / (1 + n_perm), so an
        experiment too small to show a difference cannot (one episode a cell gives p >= 1/2^tasks).
    """
    strata = [(np.asarray(a, float), np.asarray(b, float)) for a, b in strata if len(a) and len(b)]
    if not strata:
        return {"diff": math.nan, "p": math.nan}
    ncols = sum(a.shape[1] for a, _ in strata)

    def stat(pairs):
        return sum((a.mean(0) - b.mean(0)).sum() for a, b in pairs) / ncols

    obs = stat(strata)
    rng = np.random.default_rng(seed)
    pooled = [(np.concatenate([a, b]), len(a)) for a, b in strata]
    extreme = 0
    for _ in range(n_perm):
        pairs = []
        for rows, na in pooled:
            perm = rng.permutation(len(rows))
            pairs.append((rows[perm[:na]], rows[perm[na:]]))
        extreme += abs(stat(pairs)) >= abs(obs) - 1e-12
    return {"diff": float(obs), "p": (1 + extreme) / (1 + n_perm)}
