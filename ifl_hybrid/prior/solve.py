"""Solving the identification from its statistics: ridge toward nominal, the spring offset, diagnostics.

With the parameters scaled by their column scales ``s`` (design.py), the solver minimises

    |A c(theta) - b|^2 + ridge * sum_i (s_i (theta_i - theta_nominal_i))^2

from ``G = A^T A``, ``h = A^T b`` and ``b^T b`` alone. ``c(theta)`` is linear in every
parameter but the s1 spring's offset delta (its columns enter with weights
``k L_m(delta)``, design.py), so for each delta the problem is one linear ridge solve
(variable projection). The offset is found on a grid over the fitted range and refined
to full precision by a root of the profile's derivative (Brent), a deterministic
function of the statistics: summed statistics of disjoint data give the pooled fit.

The ridge is a number of reference samples: each parameter's penalty weighs what
``ridge`` samples of its column's RMS over random states would (the default 0.1 on
60,000 samples is a weight of 2e-6), so it fades as data grow. It pulls only what the data
leave undetermined: the *data resolution* ``diag((I + ridge)^-1 I)`` of the scaled
information ``I`` is 1 for a parameter the data fix and 0 for one they do not touch (held
at its nominal value). Near-collinear parameters the data fix only in sum (identified-rbd:
the s1 spring and the s1 body's first moments) are *not* flagged; the condition number is
the sign of them (docs/prior.md).

*Per-joint weighting* (``solve_weighted``, ``passes`` > 0): the joints' rows are weighted by
``w_j``, so ``G = sum_j w_j G_j`` (likewise h, b^T b), with ``w_j`` the inverse of joint j's
mean squared residual under the previous pass's fit, ``c^T G_j c - 2 c^T h_j + e_j`` over the
sample count (statistics alone: no pass over the data), normalised so that the weighted residual
energy equals the unweighted one (the ridge keeps its meaning). Unweighted, a joint with large
residuals (Baxter's s1) dictates the shared base parameters and the wrists' get bent to serve it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ifl_hybrid.errors import ConfigError
from ifl_hybrid.prior.design import SPRING_OFFSET_RANGE, IdentificationDesign
from ifl_hybrid.prior.physical import physical_fit
from ifl_hybrid.prior.regressor import standard_parameters
from ifl_hybrid.prior.statistics import IdentificationStatistics

SINGULAR_TOLERANCE = 1e-12
"""ridge = 0: the scaled information is singular when its smallest eigenvalue is below this x its largest."""
UNEXCITED_RESOLUTION = 0.5
"""A parameter whose data resolution is below this is reported (and warned about) as unexcited."""
OFFSET_GRID = 49
"""Grid points of the spring offset over +-SPRING_OFFSET_RANGE before the root refinement."""
WEIGHT_FLOOR = 1e-6
"""Per-joint weighting: a joint's mean squared residual counts as at least this x the joints' mean
(a joint fitted exactly, e.g. noise-free data, would otherwise get an infinite weight)."""


@dataclass(frozen=True)
class Solution:
    """The solved parameters (the design's ``parameter_names`` order) and the diagnostics."""

    theta: np.ndarray
    coefficients: np.ndarray
    """c: the weight of each statistics column, shape (p,)."""
    condition: float
    condition_regularised: float
    resolution: np.ndarray
    offset_at_bound: bool
    inertial: np.ndarray | None = None
    """The bodies' standard parameters (10 n,) of a physically consistent fit (``physical``), else None."""


class _Problem:
    def __init__(self, design: IdentificationDesign, G: np.ndarray, h: np.ndarray, bb: float, ridge: float):
        self.d, self.G, self.h, self.bb, self.ridge = design, G, h, bb, ridge
        self.L = len(design.linear_names)
        self.phi0 = np.concatenate([design.nominal, [design.spring_nominal[0]] if design.spring else []])
        self.scale = np.concatenate([design.scales, [design.spring_scales[0]] if design.spring else []])

    def transform(self, delta: float) -> np.ndarray:
        """T(delta), shape (p, L + 1) (p, L without spring): c = T phi."""
        if not self.d.spring:
            return np.eye(self.L)
        T = np.zeros((self.L + len(self.d.nodes), self.L + 1))
        T[: self.L, : self.L] = np.eye(self.L)
        T[self.L :, self.L] = self.d.interpolation(delta)[0]
        return T

    def scaled(self, delta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The problem at a fixed offset in phi (``Gr`` (q, q), ``hr`` (q,)) and in the scaled deviations
        ``x = s (phi - phi0)`` (``Gs`` with the ridge, ``rhs``): the objective is ``x^T Gs x - 2 x^T rhs`` + const."""
        T = self.transform(delta)
        Gr, hr = T.T @ self.G @ T, T.T @ self.h
        s = self.scale
        return Gr, hr, Gr / np.outer(s, s) + self.ridge * np.eye(len(s)), (hr - Gr @ self.phi0) / s

    def solve_at(self, delta: float) -> tuple[np.ndarray, float]:
        """The ridge solution phi at a fixed offset and the objective there."""
        Gr, hr, Gs, rhs = self.scaled(delta)
        s = self.scale
        try:
            x = np.linalg.solve(Gs, rhs)
        except np.linalg.LinAlgError as exc:
            raise ConfigError(f"{self.d.kind}: the least-squares problem is singular at spring offset "
                              f"{delta:+.3f} rad; use a ridge > 0") from exc
        phi = self.phi0 + x / s
        f = phi @ Gr @ phi - 2 * phi @ hr + self.bb + self.ridge * (x @ x + (self.d.spring_scales[1] * delta) ** 2)
        return phi, float(f)

    def reduced_base(self, delta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The quadratic in the scaled base parameters ``x_b`` left when the other columns (friction, bias,
        spring: linear and free) are eliminated at their optimum, ``x_b^T S x_b - 2 g^T x_b`` + const: S (nb, nb),
        g (nb,), and ``K`` (q - nb, nb + 1), which gives those columns' optimum ``K[:, nb] - K[:, :nb] x_b``."""
        base = self.d.base
        if base is None:
            raise ConfigError(f"{self.d.kind}: physically consistent parameters need the rigid-body parameters "
                              "in the fit (identified-rbd)")
        _, _, Gs, rhs = self.scaled(delta)
        nb = len(base.names)
        Gbr, Grr = Gs[:nb, nb:], Gs[nb:, nb:]
        K = np.linalg.solve(Grr, np.column_stack([Gbr.T, rhs[nb:]]))
        S = Gs[:nb, :nb] - Gbr @ K[:, :nb]
        return (S + S.T) / 2, rhs[:nb] - Gbr @ K[:, nb], K

    def solve_physical(self, delta: float) -> tuple[np.ndarray, np.ndarray]:
        """The physically consistent solution at a fixed offset (physical.py): phi, with its base
        parameters those of physical bodies, and the bodies' standard parameters pi (10 n,)."""
        S, g, K = self.reduced_base(delta)
        base = self.d.base
        assert base is not None
        nb, s = len(base.names), self.scale
        pi = physical_fit(S, g, base.projection, self.phi0[:nb], s[:nb], standard_parameters(self.d.arm.model),
                          self.ridge, self.d.arm.short_joint_names)
        xb = (base.projection @ pi - self.phi0[:nb]) * s[:nb]
        xr = K[:, nb] - K[:, :nb] @ xb
        return self.phi0 + np.concatenate([xb, xr]) / s, pi

    def objectives(self, deltas: np.ndarray) -> np.ndarray:
        """``solve_at``'s objective at every offset of ``deltas`` (D,), shape (D,): one batched solve
        (the offset grid of every fit, weighting pass and CV fold: most of the solver's calls)."""
        T = np.stack([self.transform(float(d)) for d in deltas])
        Tt = T.transpose(0, 2, 1)
        Gr, hr = Tt @ self.G @ T, Tt @ self.h
        s = self.scale
        Gs = Gr / np.outer(s, s) + self.ridge * np.eye(len(s))
        rhs = (hr - Gr @ self.phi0) / s
        try:
            x = np.linalg.solve(Gs, rhs[..., None])[..., 0]
        except np.linalg.LinAlgError:   # one offset is singular: the scalar path names it
            return np.asarray([self.solve_at(float(d))[1] for d in deltas])
        phi = self.phi0 + x / s
        quad = np.einsum("di,dij,dj->d", phi, Gr, phi)
        return (quad - 2 * np.einsum("di,di->d", phi, hr) + self.bb
                + self.ridge * (np.einsum("di,di->d", x, x) + (self.d.spring_scales[1] * deltas) ** 2))

    def slope(self, delta: float) -> float:
        """The derivative d objective / d delta at the optimal phi(delta) (envelope theorem)."""
        phi, _ = self.solve_at(delta)
        c = self.transform(delta) @ phi
        dc = np.zeros_like(c)
        dc[self.L :] = phi[-1] * self.d.interpolation(delta)[1]
        return float(2 * dc @ (self.G @ c - self.h) + 2 * self.ridge * self.d.spring_scales[1] ** 2 * delta)

    def information(self, phi: np.ndarray, delta: float) -> np.ndarray:
        """Scaled Gauss-Newton information J^T G J / (s s^T) over the parameter_names, square."""
        T = self.transform(delta)
        J = T
        s = self.scale
        if self.d.spring:
            dc = np.zeros(T.shape[0])
            dc[self.L :] = phi[-1] * self.d.interpolation(delta)[1]
            J = np.column_stack([T, dc])
            s = np.concatenate([s, [self.d.spring_scales[1]]])
        return (J.T @ self.G @ J) / np.outer(s, s)


def null_parameters(info: np.ndarray, names: tuple[str, ...]) -> list[str] | None:
    """Parameters in the near-null space of a scaled information matrix, or None if it is regular."""
    w, V = np.linalg.eigh(info)
    top = max(float(w[-1]), 0.0)
    null = w <= SINGULAR_TOLERANCE * top if top > 0 else np.ones_like(w, dtype=bool)
    if not null.any():
        return None
    weight = np.sum(V[:, null] ** 2, axis=1)
    return [names[i] for i in np.argsort(-weight) if weight[i] > 0.01]


def _find_offset(problem: _Problem) -> tuple[float, bool]:
    """The optimal spring offset in +-SPRING_OFFSET_RANGE and whether it lies on the bound."""
    import scipy.optimize  # here: scipy.optimize costs 0.2 s at CLI start

    grid = np.linspace(-SPRING_OFFSET_RANGE, SPRING_OFFSET_RANGE, OFFSET_GRID)
    f = problem.objectives(grid)
    i = int(np.argmin(f))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    s_lo, s_hi = problem.slope(float(lo)), problem.slope(float(hi))
    if s_lo < 0 < s_hi:
        return float(scipy.optimize.brentq(problem.slope, lo, hi, xtol=1e-15, rtol=1e-15, maxiter=200)), False
    if i == 0 and s_lo >= 0:
        return float(grid[0]), True
    if i == len(grid) - 1 and s_hi <= 0:
        return float(grid[-1]), True
    return float(grid[i]), False  # a flat profile (spring unexcited): the grid's best point


def solve_design(design: IdentificationDesign, G: np.ndarray, h: np.ndarray, bb: float, ridge: float,
                 physical: bool = False) -> Solution:
    """Minimise the ridge objective from the summed statistics (G (p, p), h (p,), bb); ``physical``: over
    physically consistent bodies only (physical.py), at the unconstrained fit's spring offset."""
    problem = _Problem(design, G, h, bb, ridge)
    names = design.parameter_names
    if ridge == 0:
        nominal_phi = problem.phi0
        null = null_parameters(problem.information(nominal_phi, design.spring_nominal[1]), names)
        if null is not None:
            raise ConfigError(f"{design.kind}: the least-squares problem is singular with ridge 0: the data do not "
                              f"determine {', '.join(null)}; give more exciting data or a ridge > 0")
    delta, at_bound = _find_offset(problem) if design.spring else (0.0, False)
    phi, inertial = problem.solve_physical(delta) if physical else (problem.solve_at(delta)[0], None)
    theta = np.concatenate([phi, [delta]]) if design.spring else phi
    info = problem.information(phi, delta)
    w = np.linalg.eigvalsh(info)
    condition = float(w[-1] / w[0]) if w[0] > 0 else float("inf")
    regularised = float((w[-1] + ridge) / (w[0] + ridge)) if w[0] + ridge > 0 else float("inf")
    resolution = np.diag(np.linalg.solve(info + ridge * np.eye(len(info)), info)) if ridge > 0 else np.ones(len(info))
    return Solution(theta, problem.transform(delta) @ phi, condition, regularised, resolution, at_bound, inertial)


def nominal_coefficients(design: IdentificationDesign) -> np.ndarray:
    """The column weights c (p,) of the design's nominal parameters: the URDF's base parameters,
    no friction or bias, the Rethink spring; what the ``nominal`` prior predicts in these columns."""
    p = len(design.columns)
    problem = _Problem(design, np.zeros((p, p)), np.zeros(p), 0.0, 0.0)
    return problem.transform(design.spring_nominal[1]) @ problem.phi0


def joint_weights(squared: np.ndarray) -> np.ndarray:
    """Row weights w_j (n,) from each joint's squared residual sum r (n,): ``mean(r) / r_j``, r_j floored at
    WEIGHT_FLOOR x mean(r), so that ``sum_j w_j r_j = sum_j r_j`` (no joint floored); ones when r is 0."""
    r = np.asarray(squared, dtype=float)
    mean = float(np.mean(r))
    if not mean > 0:
        return np.ones_like(r)
    return mean / np.maximum(r, WEIGHT_FLOOR * mean)


def solve_weighted(design: IdentificationDesign, stats: IdentificationStatistics, ridge: float,
                   passes: int = 0, physical: bool = False) -> tuple[Solution, np.ndarray]:
    """``solve_design`` on the per-joint statistics, reweighted ``passes`` times by each joint's inverse
    mean squared residual (module docstring); returns the last solution and the weights it used (n,)."""
    w = np.ones(stats.gram.shape[0])
    for k in range(passes + 1):
        sol = solve_design(design, np.einsum("j,jpq->pq", w, stats.gram), w @ stats.moment,
                           float(w @ stats.energy), ridge, physical)
        if k < passes:
            w = joint_weights(stats.squared_residuals(sol.coefficients))
    return sol, w
