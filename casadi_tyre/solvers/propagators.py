"""Exact per-mode propagators of the modal oscillators eta'' + 2 zeta omega eta' + omega^2 eta = a(t),
shared by the exponential stepper (first-order hold on a) and the time-stepped reference (zero-order
hold on a). Plain numpy: both solvers step many small independent systems at once."""

from __future__ import annotations

import numpy as np


def expm_batch(A: np.ndarray) -> np.ndarray:
    """Matrix exponentials of a batch of small matrices (scaling and squaring, Taylor to order 18)."""
    norms = np.abs(A).sum(axis=-2).max(axis=-1)
    s = np.maximum(0, np.ceil(np.log2(np.maximum(norms, 1e-300) / 0.25))).astype(int)
    X = A / (2.0 ** s)[:, None, None]
    E = np.broadcast_to(np.eye(A.shape[-1]), A.shape).copy()
    term = E.copy()
    for k in range(1, 19):
        term = term @ X / k
        E = E + term
    for _ in range(int(s.max())):
        square = s > 0
        E[square] = E[square] @ E[square]
        s = s - 1
    return E


def _augmented(basis, hold: int) -> np.ndarray:
    """Per mode the generator of [eta, eta', a, a'] (hold 1: a linear in time) or [eta, eta', a]
    (hold 0: a constant)."""
    w, zeta = basis.omega, basis.zeta
    size = 4 if hold else 3
    A = np.zeros((len(w), size, size))
    A[:, 0, 1] = 1.0
    A[:, 1, 0] = -w**2
    A[:, 1, 1] = -2 * zeta * w
    A[:, 1, 2] = 1.0  # acceleration input a
    if hold:
        A[:, 2, 3] = 1.0  # a' = slope
    return A


def zoh_propagators(basis, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order hold: per mode exp(A h) (m x 2 x 2) and the response (m x 2) of [eta, eta'] to a
    unit acceleration held constant over the step."""
    E = expm_batch(_augmented(basis, 0) * h)
    return E[:, :2, :2], E[:, :2, 2]


def foh_propagators(basis, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """First-order hold: per mode exp(A h) (m x 2 x 2) and the responses (m x 2) of [eta, eta'] to the
    start-of-step (G0) and end-of-step (G1) accelerations of an acceleration linear over the step."""
    E = expm_batch(_augmented(basis, 1) * h)
    g_v, g_c = E[:, :2, 2], E[:, :2, 3]  # responses to a(0) = 1 and to slope 1
    G1 = g_c / h
    return E[:, :2, :2], g_v - G1, G1


def quadratic_response(basis, h: float) -> np.ndarray:
    """Response (m x 2) of [eta, eta'] at h, from rest, to the acceleration a(s) = s (s - h) / 2 (unit
    second derivative, zero at both ends of the step). An acceleration with second derivative a'' differs
    from its first-order hold by a'' s (s - h) / 2 + O(h^3), so this times a'' is the leading local error
    of the first-order hold (for slow modes [-h^4/24, -h^3/12] a'')."""
    A = np.zeros((len(basis.omega), 5, 5))
    A[:, :4, :4] = _augmented(basis, 1)
    A[:, 3, 4] = 1.0  # a'' constant
    E = expm_batch(A * h)
    return E[:, :2, 4] - 0.5 * h * E[:, :2, 3]  # responses to a = s^2 / 2 and to a = s
