"""Physically consistent inertial parameters: the identification's base parameters restricted to
what real bodies can have.

A body's ten standard parameters ``pi_b`` (mass m, first moments m c, inertia about the frame
origin; regressor.py) are physical when its 4x4 *pseudo-inertia* ``J_b = [[Sigma, m c], [m c^T, m]]``
(``Sigma = tr(I)/2 1 - I``, the second moments of the mass distribution) is positive definite:
positive mass and positive second moments along every axis, which implies a positive-definite
inertia and its triangle inequalities (Wensing, Kim and Slotine 2017). ``J_b`` is linear in
``pi_b`` (Pinocchio's ``PseudoInertia``).

The identification (solve.py) fits the *base* parameters ``beta = P pi`` (regressor.py). At a fixed
spring offset its objective is a quadratic in the scaled parameters, and after the friction, bias
and spring columns are eliminated (they enter linearly and are unconstrained) a convex quadratic
``q(x_b)`` in the scaled base parameters ``x_b = s (P pi - beta0)``. The physical fit minimises

    q(x_b(pi)) + ridge * sum_b [ -log det(J0_b^-1 J_b) + tr(J0_b^-1 J_b) - 4 ]

over the standard parameters ``pi``: the second term is the Bregman divergence of the log-det
function from the URDF's bodies ``J0_b`` (Lee, Wensing and Park 2020), zero at the URDF, infinite
on the boundary of physical bodies, so it both keeps every body physical and picks, among the
bodies that share the fitted base parameters (the data see only ``beta``), the ones nearest the
URDF's. The problem is strictly convex, so Newton's method from the URDF's bodies, with a
backtracking line search that stays inside, reaches its one minimum: a deterministic function of
the statistics, so a federated fit equals the pooled one. ``ridge`` is the identification's own
(reference samples, solve.py): it fades as data grow, and the fit tends to the least-squares fit
over physical bodies.
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin

from ifl_hybrid.errors import ConfigError

PARAMETERS_PER_BODY = 10
NEWTON_TOLERANCE = 1e-12
"""Newton's method stops when half the squared Newton decrement is below this x (1 + |objective|)."""
NEWTON_STEPS = 200
"""At most this many Newton steps (it takes 10-40 on Baxter's recordings)."""


@functools.cache
def _basis() -> np.ndarray:
    """``E_k``, shape (10, 4, 4): ``J = sum_k pi_k E_k`` (the pseudo-inertia is linear in the parameters)."""
    return np.stack([pin.PseudoInertia.FromDynamicParameters(e).toMatrix() for e in np.eye(PARAMETERS_PER_BODY)])


def pseudo_inertias(pi: np.ndarray) -> np.ndarray:
    """The bodies' pseudo-inertias of standard parameters ``pi`` (10 n,), shape (n, 4, 4)."""
    return np.einsum("bk,kij->bij", np.asarray(pi, dtype=float).reshape(-1, PARAMETERS_PER_BODY), _basis())


def is_physical(pi: np.ndarray) -> np.ndarray:
    """Per body, whether its pseudo-inertia is positive definite, shape (n,) bool."""
    return np.linalg.eigvalsh(pseudo_inertias(pi))[:, 0] > 0


def _divergence(J: np.ndarray, J0_inv: np.ndarray, logdet0: np.ndarray | None = None
                ) -> tuple[float, np.ndarray, np.ndarray] | None:
    """sum_b of the log-det Bregman divergence at ``J`` (n, 4, 4), its gradient (10 n,) and Hessian (10 n, 10 n)
    in the standard parameters; None outside the physical bodies. ``logdet0``: log det J0_b (n,), when the
    caller has it (Newton's method evaluates this hundreds of times against the same J0)."""
    try:
        chol = np.linalg.cholesky(J)
    except np.linalg.LinAlgError:
        return None
    E = _basis()
    logdet = 2 * np.sum(np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)
    if logdet0 is None:
        logdet0 = -np.linalg.slogdet(J0_inv)[1]
    value = float(np.sum(-logdet + logdet0 + np.einsum("bij,bji->b", J0_inv, J) - 4))
    J_inv = np.linalg.inv(J)
    grad = (np.einsum("bij,kji->bk", J0_inv - J_inv, E)).ravel()
    A = np.einsum("bij,kjl->bkil", J_inv, E)                     # J^-1 E_k, per body
    blocks = np.einsum("bkij,blji->bkl", A, A)                     # tr(J^-1 E_k J^-1 E_l)
    n = len(J)
    hess = np.zeros((PARAMETERS_PER_BODY * n, PARAMETERS_PER_BODY * n))
    for b in range(n):
        s = slice(PARAMETERS_PER_BODY * b, PARAMETERS_PER_BODY * (b + 1))
        hess[s, s] = blocks[b]
    return value, grad, hess


def physical_fit(S: np.ndarray, g: np.ndarray, project: np.ndarray, beta0: np.ndarray, scales: np.ndarray,
                 pi0: np.ndarray, ridge: float, names: tuple[str, ...] = ()) -> np.ndarray:
    """The physical bodies' standard parameters pi (10 n,) minimising
    ``x_b^T S x_b - 2 g^T x_b + ridge * D(pi)`` with ``x_b = scales (P pi - beta0)`` and D the log-det
    divergence from the URDF's bodies (module docstring).

    Args:
        S: the reduced quadratic in the scaled base parameters, shape (nb, nb), positive semi-definite.
        g: its linear term, shape (nb,).
        project: ``P``, shape (nb, 10 n): base parameters of standard ones.
        beta0: the URDF's base parameters, shape (nb,).
        scales: the base parameters' scales (``x_b`` multiplies by them), shape (nb,).
        pi0: the URDF's standard parameters (10 n,): the start and the anchor.
        ridge: the divergence's weight (> 0), in the identification's reference samples.
        names: the bodies' joints, for the error of a URDF body that is not physical.
    """
    if not ridge > 0:
        raise ConfigError("physically consistent identification (prior.physical) needs a ridge > 0: the data "
                          "fix only the base parameters, the ridge picks the bodies among those that share them")
    J0 = pseudo_inertias(pi0)
    bad = np.flatnonzero(~is_physical(pi0))
    if len(bad):
        b = int(bad[0])
        name = names[b] if b < len(names) else f"body {b}"
        raise ConfigError(f"physically consistent identification: the URDF's body of joint {name} is not physical "
                          f"(mass {pi0[PARAMETERS_PER_BODY * b]:.4g} kg; its pseudo-inertia is not positive "
                          "definite), so the fit cannot start from it; fix its <inertial> or set prior.physical "
                          "= false")
    J0_inv = np.linalg.inv(J0)
    logdet0 = np.linalg.slogdet(J0)[1]
    Ps = project * scales[:, None]
    H_data = 2 * Ps.T @ S @ Ps

    def objective(pi: np.ndarray) -> tuple[float, np.ndarray, np.ndarray] | None:
        d = _divergence(pseudo_inertias(pi), J0_inv, logdet0)
        if d is None:
            return None
        xb = (project @ pi - beta0) * scales
        value = float(xb @ S @ xb - 2 * g @ xb) + ridge * d[0]
        return value, Ps.T @ (2 * S @ xb - 2 * g) + ridge * d[1], H_data + ridge * d[2]

    pi = np.array(pi0, dtype=float)
    current = objective(pi)
    assert current is not None
    for _ in range(NEWTON_STEPS):
        value, grad, hess = current
        try:
            step = -np.linalg.solve(hess, grad)
        except np.linalg.LinAlgError:  # singular in floating point (a body at the edge, a tiny ridge)
            step = -np.linalg.lstsq(hess, grad, rcond=None)[0]
        decrement = float(-grad @ step)
        if decrement / 2 <= NEWTON_TOLERANCE * (1 + abs(value)):
            break
        t = 1.0
        while True:  # backtracking: stay among physical bodies, and descend (Armijo)
            trial = objective(pi + t * step)
            if trial is not None and trial[0] <= value - 0.25 * t * decrement:
                break
            t /= 2
            if t < 1e-20:
                return pi
        pi, current = pi + t * step, trial
    return pi
