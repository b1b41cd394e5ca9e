"""What the measured values determine of the fitted parameters: the
log-residual Jacobian at the optimum, its singular directions, and the
linearised profile of the worst-determined parameter."""

from __future__ import annotations

import dataclasses as dc

import numpy as np

__all__ = ["jacobian", "Identifiability", "identifiability", "linearised_profile", "NULL_SHARE",
           "DETERMINED_SD"]

# A direction whose singular value is below this share of the largest is one
# the data cannot tell apart from no change.
NULL_SHARE = 1e-2
# A parameter is determined when its linearised posterior sd (the error
# model's, about the optimum, the candidates' box as a uniform prior) is at
# most this share of its value: the data fix it to a per cent.
DETERMINED_SD = 0.01
# The unit cube's uniform prior as a Gaussian's precision per coordinate.
_PRIOR_PRECISION = 12.0


def jacobian(residuals, u0, steps, *, central: bool = True):
    """Finite-difference Jacobian of ``residuals`` at ``u0``.

    Parameters
    ----------
    residuals : callable
        ``residuals(list of points) -> list of residual vectors``, one batch
        (so that the points run in parallel).
    u0 : array (n,)
        The point, in the unit cube.
    steps : array (n,)
        Step per coordinate; a step that would leave [0, 1] is taken the
        other way (one-sided there).
    central : bool
        Central differences (``2 n`` points) or forward ones (``n``).

    Returns
    -------
    (J (m, n), r0 (m,))
    """
    u0 = np.asarray(u0, float)
    n = len(u0)
    points, plan = [u0], []
    for j in range(n):
        h = float(steps[j])
        up, down = u0[j] + h <= 1.0 + 1e-12, u0[j] - h >= -1e-12
        if central and up and down:
            plan.append((len(points), len(points) + 1, 2 * h))
            points += [_moved(u0, j, h), _moved(u0, j, -h)]
        elif up:
            plan.append((len(points), 0, h))
            points.append(_moved(u0, j, h))
        else:
            plan.append((0, len(points), h))
            points.append(_moved(u0, j, -h))
    values = [np.asarray(r, float) for r in residuals(points)]
    r0 = values[0]
    J = np.column_stack([(values[a] - values[b]) / h for a, b, h in plan])
    return J, r0


def _moved(u, j, h):
    v = np.array(u, float)
    v[j] = min(max(v[j] + h, 0.0), 1.0)
    return v


@dc.dataclass
class Identifiability:
    """What the log-residual Jacobian at the optimum says of the parameters."""

    names: list
    jacobian: np.ndarray          # (m, n), d log-residual / d unit coordinate
    singular_values: np.ndarray   # (n,), zeros where n > m
    directions: np.ndarray        # (n, n), column k the k-th right singular vector
    null: list                    # indices k of the directions the data cannot tell apart
    spread: np.ndarray            # (n,) linearised spread per unit coordinate
    worst: int                    # the worst-determined parameter
    # (n,) the linearised posterior sd of each parameter over its value
    # (nan where the error model or the values are not given)
    relative_sd: np.ndarray | None = None

    @property
    def rank(self) -> int:
        """Directions at or above the threshold: what the data determine."""
        return len(self.names) - len(self.null)

    @property
    def sensitivity(self) -> np.ndarray:
        """Per parameter, the norm of its Jacobian column: the change of the
        log residuals over its whole range, by the linearised model."""
        return np.linalg.norm(self.jacobian, axis=0)

    @property
    def determined_share(self) -> np.ndarray:
        """Per parameter, the length of its axis's projection on the
        determined directions: 1 when the data fix it (alone or with
        others), 0 when no residual moves with it."""
        kept = [k for k in range(len(self.names)) if k not in self.null]
        return np.linalg.norm(self.directions[:, kept], axis=1)

    @property
    def determined(self) -> list:
        """The parameters the data determine to :data:`DETERMINED_SD` of their value."""
        if self.relative_sd is None:
            return []
        return [n for n, s in zip(self.names, self.relative_sd) if s <= DETERMINED_SD]

    def combination(self, k: int, share: float = 0.25) -> list:
        """(name, component) of direction ``k``'s parameters above ``share``
        of its largest component, largest first."""
        v = self.directions[:, k]
        top = np.max(np.abs(v))
        order = np.argsort(-np.abs(v))
        return [(self.names[j], float(v[j])) for j in order if abs(v[j]) >= share * top]


def identifiability(J, names, *, null_share: float = NULL_SHARE, residual_sd=None,
                    values=None, spans=None) -> Identifiability:
    """Singular values and directions of ``J`` (residuals against unit
    coordinates), the directions below ``null_share`` of the largest
    singular value (and every direction beyond the number of residuals),
    and the worst-determined parameter: the largest
    ``sqrt(((J^T J + eps I)^-1)_jj)``, ``eps = (null_share s_max)^2``.

    With ``residual_sd`` (each residual's sd), ``values`` and ``spans``
    (d value / d unit coordinate at the optimum) also each parameter's
    linearised posterior sd over its value: ``sqrt(C_jj) span_j / |value_j|``
    (over ``span_j / 100`` where the value is smaller than that),
    ``C = (J^T W J + 12 I)^-1``, ``W = diag(1 / sd^2)``, the unit box a
    uniform prior (variance 1/12)."""
    J = np.asarray(J, float)
    m, n = J.shape
    _, s, vt = np.linalg.svd(J, full_matrices=True)
    singular = np.zeros(n)
    singular[:len(s)] = s
    top = singular[0] if singular[0] > 0 else 1.0
    null = [k for k in range(n) if singular[k] < null_share * top]
    eps = (null_share * top) ** 2
    spread = np.sqrt(np.diag(np.linalg.inv(J.T @ J + eps * np.eye(n))))
    relative = None
    if residual_sd is not None and values is not None and spans is not None:
        Jw = J / np.asarray(residual_sd, float)[:, None]
        cov = np.linalg.inv(Jw.T @ Jw + _PRIOR_PRECISION * np.eye(n))
        # over the value, or over a hundredth of the span of a value near 0
        # (a null offset, a friction at none), which no per cent of it measures
        scale = np.maximum(np.abs(np.asarray(values, float)),
                           0.01 * np.abs(np.asarray(spans, float)))
        with np.errstate(divide="ignore", invalid="ignore"):
            relative = np.sqrt(np.diag(cov)) * np.abs(np.asarray(spans, float)) / scale
        relative = np.where(np.isfinite(relative), relative, np.inf)
    return Identifiability(list(names), J, singular, vt.T, null, spread, int(np.argmax(spread)),
                           relative)


def linearised_profile(J, r0, u0, j: int, grid, *, damping: float = 1e-3):
    """Points along parameter ``j`` (its unit coordinate on ``grid``) with
    the other coordinates re-fitted, by the linearised residuals, to undo
    what moving ``j`` does (``min |J_o du_o + J_j du_j|``: bounded least
    squares inside the unit cube, damped by ``damping`` times the largest
    singular value so that what the data do not determine stays put), and
    the objective ``|r0 + J (u - u0)|^2`` the linear model predicts there.
    The re-fit compensates; it does not also descend from an unconverged
    ``u0``: with more parameters than residuals that would zero the linear
    model far outside where it holds."""
    from scipy.optimize import lsq_linear

    J, r0, u0 = np.asarray(J, float), np.asarray(r0, float), np.asarray(u0, float)
    others = [k for k in range(len(u0)) if k != j]
    top = np.linalg.norm(J, 2) if J.size else 0.0
    lam = damping * (top if top > 0 else 1.0)
    A = np.vstack([J[:, others], lam * np.eye(len(others))]) if others else None
    points, predicted = [], []
    for x in grid:
        point = u0.copy()
        point[j] = x
        if others:
            b = np.concatenate([-J[:, j] * (x - u0[j]), np.zeros(len(others))])
            rest = lsq_linear(A, b, bounds=(-u0[others], 1.0 - u0[others]), method="bvls")
            point[others] = np.clip(u0[others] + rest.x, 0.0, 1.0)  # rounding only
        points.append(point)
        predicted.append(float(np.sum((r0 + J @ (point - u0)) ** 2)))
    return points, predicted
