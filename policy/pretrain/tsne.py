"""Exact t-SNE (van der Maaten and Hinton 2008) in numpy: enough for a few thousand points.

scikit-learn is not installed here; this is the textbook algorithm: perplexity-calibrated Gaussian
affinities (binary search on each point's precision), symmetrised; Student-t low-dimensional
affinities; gradient descent with momentum 0.5 -> 0.8, early exaggeration 12 for the first 250
iterations, and per-coordinate adaptive gains. O(N^2) memory and time per iteration.
"""

from __future__ import annotations

import numpy as np


def _affinities(x: np.ndarray, perplexity: float, tol: float = 1e-5, iters: int = 50) -> np.ndarray:
    n = len(x)
    sq = np.sum(x * x, 1)
    d = np.maximum(sq[:, None] + sq[None, :] - 2 * x @ x.T, 0.0)
    target = np.log(perplexity)
    p = np.zeros((n, n))
    for i in range(n):
        lo, hi, beta = -np.inf, np.inf, 1.0
        di = np.delete(d[i], i)
        for _ in range(iters):
            w = np.exp(-(di - di.min()) * beta)
            s = w.sum()
            h = np.log(s) + beta * np.sum((di - di.min()) * w) / s
            if abs(h - target) < tol:
                break
            if h > target:
                lo = beta
                beta = beta * 2 if hi == np.inf else (beta + hi) / 2
            else:
                hi = beta
                beta = beta / 2 if lo == -np.inf else (beta + lo) / 2
        p[i, np.arange(n) != i] = w / s
    p = (p + p.T) / (2 * n)
    return np.maximum(p, 1e-12)


def tsne(x: np.ndarray, dims: int = 2, perplexity: float = 30.0, iters: int = 750, seed: int = 0,
         lr: float | None = None) -> np.ndarray:
    """Embed (N, D) points into (N, dims). Deterministic for a given seed."""
    x = np.asarray(x, np.float64)
    n = len(x)
    if n < 4:
        return np.zeros((n, dims))
    x = (x - x.mean(0)) / (x.std() + 1e-12)
    perplexity = min(perplexity, (n - 1) / 3)
    p = _affinities(x, perplexity)
    rng = np.random.default_rng(seed)
    y = rng.normal(0, 1e-4, (n, dims))
    vel, gains = np.zeros_like(y), np.ones_like(y)
    lr = lr if lr is not None else max(n / 12.0, 50.0)  # the "auto" learning rate of openTSNE / sklearn
    for it in range(iters):
        pe = p * 12.0 if it < 250 else p
        sq = np.sum(y * y, 1)
        num = 1.0 / (1.0 + np.maximum(sq[:, None] + sq[None, :] - 2 * y @ y.T, 0.0))
        np.fill_diagonal(num, 0.0)
        q = np.maximum(num / num.sum(), 1e-12)
        pq = (pe - q) * num
        grad = 4.0 * ((np.diag(pq.sum(1)) - pq) @ y)
        mom = 0.5 if it < 250 else 0.8
        gains = np.where(np.sign(grad) != np.sign(vel), gains + 0.2, gains * 0.8).clip(0.01)
        vel = mom * vel - lr * gains * grad
        y = y + vel
        y -= y.mean(0)
    return y
