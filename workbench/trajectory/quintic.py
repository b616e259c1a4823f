"""The motion a ROS ``joint_trajectory_controller`` executes from a ``JointTrajectory`` whose points carry
positions, velocities and accelerations: on each interval [t_k, t_k+1], per joint, the quintic polynomial
matching position, velocity and acceleration at both ends (ros2_controllers ``interpolation_methods::SPLINE``,
ROS 1 ``QuinticSplineSegment``; the same coefficients). numpy only: the exporter and the verifier both use it.
"""

from __future__ import annotations

import numpy as np


def coefficients(q0, v0, a0, q1, v1, a1, T: float) -> np.ndarray:
    """(6, n) coefficients c0..c5 of q(tau) = sum c_k tau^k, tau in [0, T] s, for n joints."""
    q0, v0, a0, q1, v1, a1 = (np.asarray(x, dtype=float) for x in (q0, v0, a0, q1, v1, a1))
    T2, T3 = T * T, T * T * T
    T4, T5 = T3 * T, T3 * T2
    c3 = (-20 * q0 + 20 * q1 - 3 * a0 * T2 + a1 * T2 - 12 * v0 * T - 8 * v1 * T) / (2 * T3)
    c4 = (30 * q0 - 30 * q1 + 3 * a0 * T2 - 2 * a1 * T2 + 16 * v0 * T + 14 * v1 * T) / (2 * T4)
    c5 = (-12 * q0 + 12 * q1 - a0 * T2 + a1 * T2 - 6 * v0 * T - 6 * v1 * T) / (2 * T5)
    return np.stack([q0, v0, 0.5 * a0, c3, c4, c5])


def evaluate(c: np.ndarray, tau: np.ndarray, derivative: int = 0) -> np.ndarray:
    """(len(tau), n) values (rad, rad/s, rad/s^2 for derivative 0, 1, 2) at the times ``tau`` (s)."""
    tau = np.asarray(tau, dtype=float).reshape(-1, 1)
    out = np.zeros((tau.shape[0], c.shape[1]))
    for k in range(derivative, 6):
        factor = float(np.prod(np.arange(k - derivative + 1, k + 1))) if derivative else 1.0
        out += factor * c[k] * tau ** (k - derivative)
    return out


def max_abs_velocity(c: np.ndarray, T: float) -> np.ndarray:
    """Per joint, max over [0, T] of |dq/dt| (rad/s), exact: endpoints and the real roots of
    d2q/dt2 = 0 (a cubic) inside the interval."""
    n = c.shape[1]
    out = np.zeros(n)
    for j in range(n):
        d1 = np.array([c[1, j], 2 * c[2, j], 3 * c[3, j], 4 * c[4, j], 5 * c[5, j]])  # ascending powers
        d2 = np.array([d1[1], 2 * d1[2], 3 * d1[3], 4 * d1[4]])
        taus = [0.0, T]
        if np.any(d2[1:] != 0):
            roots = np.polynomial.polynomial.polyroots(d2)
            taus += [float(r.real) for r in np.atleast_1d(roots) if abs(r.imag) < 1e-9 and 0.0 < r.real < T]
        vals = np.polynomial.polynomial.polyval(np.array(taus), d1)
        out[j] = float(np.max(np.abs(vals)))
    return out


def segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean joint-space distance (rad) of each row of ``points`` to the straight segment [a, b]."""
    d = b - a
    L2 = float(d @ d)
    if L2 <= 0.0:
        return np.linalg.norm(points - a, axis=1)
    s = np.clip((points - a) @ d / L2, 0.0, 1.0)
    return np.linalg.norm(points - (a + s[:, None] * d), axis=1)


def _all_coefficients(q, v, a, t) -> tuple[np.ndarray, np.ndarray]:
    """(6, K, n) coefficients of the K intervals at once, and their durations (K,) s."""
    T = np.diff(t)
    Tc = np.where(T > 0, T, 1.0)[:, None]
    c = coefficients(q[:-1], v[:-1], a[:-1], q[1:], v[1:], a[1:], 1.0)  # shapes only; redone per T below
    q0, v0, a0, q1, v1, a1 = q[:-1], v[:-1], a[:-1], q[1:], v[1:], a[1:]
    T2, T3 = Tc * Tc, Tc ** 3
    c[3] = (-20 * q0 + 20 * q1 - 3 * a0 * T2 + a1 * T2 - 12 * v0 * Tc - 8 * v1 * Tc) / (2 * T3)
    c[4] = (30 * q0 - 30 * q1 + 3 * a0 * T2 - 2 * a1 * T2 + 16 * v0 * Tc + 14 * v1 * Tc) / (2 * T3 * Tc)
    c[5] = (-12 * q0 + 12 * q1 - a0 * T2 + a1 * T2 - 6 * v0 * Tc - 6 * v1 * Tc) / (2 * T3 * T2)
    return c, T


def _samples(c: np.ndarray, T: np.ndarray, samples: int) -> np.ndarray:
    """(K, S, n) positions at ``samples`` interior times of every interval."""
    frac = np.linspace(0.0, 1.0, samples + 2)[1:-1]
    tau = T[:, None] * frac[None, :]  # (K, S)
    out = np.zeros((c.shape[1], samples, c.shape[2]))
    for k in range(6):
        out += c[k][:, None, :] * (tau ** k)[:, :, None]
    return out


def deviation_per_interval(q: np.ndarray, v: np.ndarray, a: np.ndarray, t: np.ndarray,
                           samples: int = 24) -> np.ndarray:
    """For each interval k, the largest joint-space distance (rad) between the executed quintic and the
    straight segment q_k -> q_k+1 (sampled at ``samples`` interior times)."""
    if len(q) < 2:
        return np.zeros(0)
    c, T = _all_coefficients(q, v, a, t)
    pts = _samples(c, T, samples)  # (K, S, n)
    d = (q[1:] - q[:-1])[:, None, :]
    L2 = np.sum(d * d, axis=2)  # (K, 1)
    rel = pts - q[:-1][:, None, :]
    s = np.clip(np.sum(rel * d, axis=2) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0) * (L2 > 0)
    dev = np.linalg.norm(rel - s[:, :, None] * d, axis=2).max(axis=1)
    return np.where(T > 0, dev, np.inf)


def position_range(c: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Per joint, the exact (min, max) of q over [0, T] (rad): endpoints and the real roots of dq/dt (a quartic)."""
    n = c.shape[1]
    lo, hi = np.zeros(n), np.zeros(n)
    for j in range(n):
        d1 = np.array([c[1, j], 2 * c[2, j], 3 * c[3, j], 4 * c[4, j], 5 * c[5, j]])
        taus = [0.0, T]
        if np.any(d1[1:] != 0):
            roots = np.polynomial.polynomial.polyroots(d1)
            taus += [float(r.real) for r in np.atleast_1d(roots) if abs(r.imag) < 1e-9 and 0.0 < r.real < T]
        vals = np.polynomial.polynomial.polyval(np.array(taus), c[:, j])
        lo[j], hi[j] = float(vals.min()), float(vals.max())
    return lo, hi


def limit_excess_per_interval(q: np.ndarray, v: np.ndarray, a: np.ndarray, t: np.ndarray, lower: np.ndarray,
                              upper: np.ndarray) -> np.ndarray:
    """For each interval, how far (rad, >= 0) the executed quintic goes beyond the joint limits: exactly (roots
    of the velocity) on the intervals whose samples come within a margin of a limit, else 0. The margin bounds
    how far the curve can move between two samples (sample spacing x a bound of its speed there), so an
    interval whose samples all keep that margin cannot cross a limit."""
    out = np.zeros(max(len(q) - 1, 0))
    if len(q) < 2:
        return out
    samples = 24
    c, T = _all_coefficients(q, v, a, t)
    pts = np.concatenate([q[:-1][:, None, :], _samples(c, T, samples), q[1:][:, None, :]], axis=1)
    step = T / (samples + 1)  # s between samples
    speed = np.abs(np.diff(pts, axis=1)).max(axis=(1, 2)) / np.where(step > 0, step, 1.0)  # rad/s, sampled
    margin = 4.0 * step * speed + 1e-6  # rad (x4: the sampled speed under-reads the peak)
    gap = np.minimum(pts - lower, upper - pts).min(axis=(1, 2))  # rad to the nearest limit, over the samples
    near = np.flatnonzero((gap < margin) | (T <= 0))
    for k in near:
        T = float(t[k + 1] - t[k])
        if T <= 0:
            out[k] = np.inf
            continue
        lo, hi = position_range(coefficients(q[k], v[k], a[k], q[k + 1], v[k + 1], a[k + 1], T), T)
        out[k] = float(max(np.max(lower - lo), np.max(hi - upper), 0.0))
    return out
