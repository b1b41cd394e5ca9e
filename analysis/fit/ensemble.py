"""The rigs consistent with a fit: an ensemble with weights, and each
predicted value as a median member and a 90 % interval.

Error model: each measured value is the model's times ``exp(eps)``,
``eps ~ N(0, sd^2)`` independent, ``sd^2`` the measurement error's (the
targets file's ``log_sd``, 0.1 for Table 3) plus the model's own misfit,
the RMS log residual at the optimum (a fit that cannot match its targets
gets intervals as wide as its misfit, not the measurement's); the prior is uniform over the
candidates' bounds (the unit cube). The posterior is sampled by MCMC
(``emcee``) on a surrogate of the fitted log residuals, a quadratic (no
cross terms) in the unit coordinates fitted by least squares to every
evaluation of the search; ``members`` points drawn from the chain are then
run for real on every target run, and importance weights
``exp(-(S - S_surrogate) / (2 sd^2))`` (``S`` the sum of squared
log residuals) correct the surrogate's error. The effective sample size
``(sum w)^2 / sum w^2`` says how many of them count.

A member is a whole rig, run: a value is reported as that of the member
whose value is nearest the weighted median, with the weighted 5-95 %
interval of the members' values (the rigs' spread) and of their values
with the measurement error added (what a measurement would give), which is
the interval a held-out measured value is judged against.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np

__all__ = ["measurement_sd", "Surrogate", "fit_surrogate", "linear_surrogate", "chi_square",
           "sample_surrogate", "importance_weights",
           "weighted_quantile", "predictive_quantiles", "summarise", "Ensemble", "QUANTILES"]

QUANTILES = (0.05, 0.5, 0.95)


def measurement_sd(column: str, error_sd: float, own: dict | None = None) -> float:
    """The measurement error's sd in log of a stored column: its ``own``
    (a measured log's IAE: the spread its readings' noise gives), else a
    measured value's ``error_sd``, a ratio of two measured values' sqrt(2)
    times it, none for a parameter (``p:``)."""
    if own and column in own:
        return float(own[column])
    if column.startswith("p:"):
        return 0.0
    return error_sd * math.sqrt(2.0) if column.startswith("ratio:") else error_sd


@dc.dataclass
class Surrogate:
    """Log residuals as ``features(u) @ coefficients``; ``rms`` its fit error."""

    coefficients: np.ndarray     # (features, residuals)
    quadratic: bool
    rms: float
    points: int

    def features(self, u) -> np.ndarray:
        u = np.atleast_2d(np.asarray(u, float))
        parts = [np.ones((len(u), 1)), u] + ([u ** 2] if self.quadratic else [])
        return np.hstack(parts)

    def residuals(self, u) -> np.ndarray:
        return self.features(u) @ self.coefficients


def fit_surrogate(units, residuals, *, ridge: float = 1e-6) -> Surrogate:
    """Least squares (ridge ``ridge`` times the points) of each residual on
    1, u and u^2; linear only when there are fewer than three points per
    quadratic feature."""
    U = np.asarray(units, float)
    R = np.asarray(residuals, float)
    n = U.shape[1]
    quadratic = len(U) >= 3 * (2 * n + 1)
    s = Surrogate(np.zeros((1 + n * (2 if quadratic else 1), R.shape[1])), quadratic, 0.0,
                  len(U))
    X = s.features(U)
    A = X.T @ X + ridge * len(U) * np.eye(X.shape[1])
    s.coefficients = np.linalg.solve(A, X.T @ R)
    s.rms = float(np.sqrt(np.mean((X @ s.coefficients - R) ** 2)))
    return s


def linear_surrogate(J, r0, u0) -> Surrogate:
    """The residuals' tangent at ``u0``, ``r0 + J (u - u0)``: the surrogate
    of a fit on many residuals (a log's samples), whose posterior is narrow
    beside the search's spread, so that the search's quadratic would miss
    it; importance weights correct its curvature."""
    J, r0, u0 = np.asarray(J, float), np.asarray(r0, float), np.asarray(u0, float)
    return Surrogate(np.vstack([r0 - J @ u0, J.T]), False, 0.0, 2 * len(u0) + 1)


def chi_square(residuals, error_sd) -> np.ndarray:
    """``sum((r / sd)^2)`` per row of ``residuals`` (``error_sd`` one sd or one per residual)."""
    r = np.atleast_2d(np.asarray(residuals, float))
    return np.sum((r / np.asarray(error_sd, float)) ** 2, axis=1)


def _log_posterior(surrogate: Surrogate, error_sd):
    def log_prob(u):
        u = np.atleast_2d(u)
        inside = np.all((u >= 0.0) & (u <= 1.0), axis=1)
        out = np.full(len(u), -np.inf)
        if inside.any():
            out[inside] = -0.5 * chi_square(surrogate.residuals(u[inside]), error_sd)
        return out

    return log_prob


def sample_surrogate(surrogate: Surrogate, start, error_sd, members: int, seed: int,
                     *, steps: int = 3000, walkers: int | None = None,
                     spread=0.02) -> np.ndarray:
    """``members`` points of the surrogate's posterior (the chain's second
    half, drawn without repeats), walkers started within ``spread`` (one
    or one per coordinate) of ``start``; ``error_sd`` one sd or one per
    residual."""
    import emcee

    start = np.asarray(start, float)
    n = len(start)
    walkers = walkers or max(32, 2 * n + 2)
    rng = np.random.default_rng(seed)
    p0 = np.clip(start + np.asarray(spread, float) * rng.standard_normal((walkers, n)),
                 0.0, 1.0)
    sampler = emcee.EnsembleSampler(walkers, n, _log_posterior(surrogate, error_sd),
                                    vectorize=True)
    sampler.random_state = np.random.RandomState(seed).get_state()  # its moves' draws
    sampler.run_mcmc(p0, steps, progress=False)
    chain = sampler.get_chain(discard=steps // 2, flat=True)
    picked = rng.choice(len(chain), size=min(members, len(chain)), replace=False)
    return chain[np.sort(picked)]


def importance_weights(real_chi_square, surrogate_chi_square) -> np.ndarray:
    """Normalised weights of points drawn from the surrogate's posterior for
    the real one, from each point's :func:`chi_square` on both; a point
    whose runs failed (nan) weighs nothing."""
    real = np.asarray(real_chi_square, float)
    sur = np.asarray(surrogate_chi_square, float)
    log_w = -0.5 * (real - sur)
    log_w[~np.isfinite(log_w)] = -np.inf
    if not np.isfinite(log_w).any():
        return np.zeros_like(log_w)
    w = np.exp(log_w - np.max(log_w))
    return w / w.sum()


def effective_size(weights) -> float:
    w = np.asarray(weights, float)
    return float(w.sum() ** 2 / np.sum(w ** 2)) if w.sum() > 0 else 0.0


def weighted_quantile(values, weights, q) -> float:
    """The ``q`` quantile of ``values`` weighted by ``weights`` (the inverse
    of the weighted step CDF at its midpoints)."""
    v = np.asarray(values, float)
    w = np.asarray(weights, float)
    keep = np.isfinite(v) & (w > 0)
    v, w = v[keep], w[keep]
    if not len(v):
        return math.nan
    order = np.argsort(v)
    v, w = v[order], w[order]
    cdf = (np.cumsum(w) - 0.5 * w) / w.sum()
    return float(np.interp(q, cdf, v))


def predictive_quantiles(values, weights, error_sd: float, qs=QUANTILES) -> list:
    """Quantiles of the members' values times ``exp(eps)``, ``eps ~ N(0,
    error_sd^2)``: the mixture of log-normals, solved by bisection in log."""
    from scipy.special import ndtr

    v = np.asarray(values, float)
    w = np.asarray(weights, float)
    keep = np.isfinite(v) & (v > 0) & (w > 0)
    if not keep.any():
        return [math.nan] * len(qs)
    logs, w = np.log(v[keep]), w[keep] / w[keep].sum()

    def cdf(x):
        return float(np.sum(w * ndtr((x - logs) / error_sd)))

    out = []
    for q in qs:
        lo, hi = logs.min() - 8 * error_sd, logs.max() + 8 * error_sd
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if cdf(mid) < q else (lo, mid)
        out.append(float(math.exp(0.5 * (lo + hi))))
    return out


def summarise(values, weights, error_sd: float) -> dict:
    """One predicted quantity over the members: the weighted median, the
    member nearest it (index and value), the 90 % interval of the rigs and
    the predictive one with the measurement error."""
    v = np.asarray(values, float)
    w = np.asarray(weights, float)
    low, median, high = (weighted_quantile(v, w, q) for q in QUANTILES)
    candidates = np.flatnonzero(np.isfinite(v) & (w > 0))
    member = None
    if candidates.size:
        member = int(candidates[np.argmin(np.abs(v[candidates] - median))])
    plow, _, phigh = predictive_quantiles(v, w, error_sd) if error_sd > 0 else (low, 0, high)
    return {"median": median, "member": member,
            "value": None if member is None else float(v[member]),
            "low": low, "high": high, "predictive_low": plow, "predictive_high": phigh}


@dc.dataclass
class Ensemble:
    """The members (unit points), their weights and what they predict.

    ``quantities`` maps a label to its values over the members, ``summary``
    to :func:`summarise`; ``recheck`` holds the members run again from
    nothing and the largest relative difference from their stored values."""

    units: np.ndarray
    weights: np.ndarray
    objective: np.ndarray
    surrogate_objective: np.ndarray
    error_sd: float
    surrogate: Surrogate
    quantities: dict
    summary: dict
    seed: int
    evaluations: int = 0
    recheck: dict = dc.field(default_factory=dict)
    # error_sd is hypot(measurement_sd, model_sd), a value's; a log sample's
    # is its noise times sample_scale.
    model_sd: float = 0.0
    measurement_sd: float = 0.0
    sample_scale: float = 1.0

    @property
    def size(self) -> int:
        return len(self.weights)

    @property
    def effective_size(self) -> float:
        return effective_size(self.weights)
