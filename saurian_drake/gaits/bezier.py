"""Bézier virtual constraints q_b = h(s(Θ)) of eqs. (39)-(40).

The four actuated joints, in the role order of q_s ([h_stance, h_swing,
k_stance, k_swing]), follow Bézier polynomials of degree M in the normalized
phase s = (Θ - Θ⁺)/(Θ⁻ - Θ⁺) ∈ [0, 1]. Θ decreases through a step, so
Θ⁺ > Θ⁻ and s rises from 0 to 1. Derivatives are given with respect to Θ,
the variable a controller differentiates along.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
from scipy.special import comb


def bernstein(degree: int, s) -> np.ndarray:
    """Bernstein basis b_{i,M}(s), shape (len(s), M + 1)."""
    s = np.atleast_1d(np.asarray(s, float))[:, None]
    i = np.arange(degree + 1)[None, :]
    return comb(degree, i) * s**i * (1.0 - s) ** (degree - i)


def bezier(coefficients: np.ndarray, s, order: int = 0) -> np.ndarray:
    """Value (order 0) or s-derivative of Bézier curves, shape (rows, len(s)).

    `coefficients` is (rows, M + 1); each row is one curve (eq. 39).
    """
    c = np.atleast_2d(np.asarray(coefficients, float))
    degree = c.shape[1] - 1
    factor = 1.0
    for _ in range(order):
        if c.shape[1] == 1:
            return np.zeros((c.shape[0], np.size(s)))
        factor *= c.shape[1] - 1
        c = np.diff(c, axis=1)
    return factor * c @ bernstein(degree - order, s).T


def bernstein_to_power(degree: int) -> np.ndarray:
    """P with Σ β_i b_{i,M}(s) = Σ_k (β P)_k s^k."""
    p = np.zeros((degree + 1, degree + 1))
    for i in range(degree + 1):
        for k in range(i, degree + 1):
            p[i, k] = comb(degree, i) * comb(degree - i, k - i) * (-1) ** (k - i)
    return p


@dataclasses.dataclass(frozen=True)
class VirtualConstraints:
    """q_b = h(s), s = (Θ - Θ⁺)/(Θ⁻ - Θ⁺): one gait's actuated references."""

    # Bézier coefficients β, (4, M + 1), rows in the joint order of q_s (rad).
    coefficients: np.ndarray
    # Θ at the start of the step, Θ⁺* (rad).
    theta_plus: float
    # Θ at the end of the step, Θ⁻* (rad).
    theta_minus: float

    @property
    def degree(self) -> int:
        return self.coefficients.shape[1] - 1

    @property
    def theta_span(self) -> float:
        """Θ⁻ - Θ⁺ (rad, negative for a forward step)."""
        return self.theta_minus - self.theta_plus

    def phase(self, theta) -> np.ndarray:
        """s(Θ) of eq. (40); not clipped, so it extrapolates beyond [0, 1]."""
        return (np.asarray(theta, float) - self.theta_plus) / self.theta_span

    @functools.cached_property
    def _power(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Power-basis coefficients (in s) of h, h', h''; rows as `coefficients`."""
        a = np.asarray(self.coefficients, float) @ bernstein_to_power(self.degree)
        k = np.arange(a.shape[1])
        a1 = a[:, 1:] * k[1:]
        a2 = a1[:, 1:] * k[1:-1]
        return a, a1, a2

    def derivatives(self, theta) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """h(s(Θ)), ∂h/∂Θ, ∂²h/∂Θ², each (4, len(Θ)) (rad, rad/rad, rad/rad²)."""
        s = self.phase(np.atleast_1d(theta))
        a, a1, a2 = self._power
        powers = s[None, :] ** np.arange(a.shape[1])[:, None]
        span = self.theta_span
        return a @ powers, a1 @ powers[:-1] / span, a2 @ powers[:-2] / span**2

    def q_b(self, theta) -> np.ndarray:
        """h(s(Θ)), shape (4, len(Θ)) (rad)."""
        return self.derivatives(theta)[0]
