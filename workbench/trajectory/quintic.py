"""The motion a ROS ``joint_trajectory_controller`` executes from a ``JointTrajectory`` whose points carry
positions, velocities and accelerations: on each interval [t_k, t_k+1], per joint, the quintic polynomial
matching position, velocity and acceleration at both ends (ros2_controllers ``interpolation_methods::SPLINE``,
ROS 1 ``QuinticSplineSegment``; the same coefficients). numpy only: the exporter and the verifier both use it.
"""

from __future__ import annotations

import numpy as np


def coefficients(q0, v0, a0, q1, v1, a1, T) -> np.ndarray:
    """(6, n) coefficients c0..c5 of q(tau) = sum c_k tau^k, tau in [0, T] s, for n joints; with (K, n) end
    values and T of shape (K, 1), (6, K, n) for K intervals at once (the same arithmetic, element by element)."""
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


def _roots_inside(p: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(M, m) the real roots inside (0, T_r) of each row r of ``p`` (M, m + 1; ascending powers), NaN elsewhere:
    ``np.polynomial.polynomial.polyroots`` row by row (trailing zero coefficients dropped, then the roots of
    degree 1 by division and of higher degrees as the eigenvalues of the same companion matrix), in batches of
    one degree: one LAPACK call for all the rows of a degree instead of one per row."""
    M, m1 = p.shape
    out = np.full((M, m1 - 1), np.nan)
    nonzero = p != 0
    degree = np.where(nonzero.any(axis=1), m1 - 1 - np.argmax(nonzero[:, ::-1], axis=1), 0)
    for d in range(1, m1):
        rows = np.flatnonzero(degree == d)
        if not rows.size:
            continue
        c = p[rows, :d + 1]
        if d == 1:
            r = (-c[:, 0] / c[:, 1])[:, None].astype(complex)
        else:
            mat = np.zeros((len(rows), d, d))
            mat[:, np.arange(1, d), np.arange(d - 1)] = 1.0  # polycompanion: ones below the diagonal,
            mat[:, :, -1] -= c[:, :-1] / c[:, -1:]  # minus the normalised coefficients in the last column
            r = np.linalg.eigvals(mat[:, ::-1, ::-1])
        inside = (np.abs(r.imag) < 1e-9) & (r.real > 0.0) & (r.real < T[rows, None])
        out[rows, :d] = np.where(inside, r.real, np.nan)
    return out


def _polyval(x: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``np.polynomial.polynomial.polyval`` (Horner, the same order of operations) of each row's own
    polynomial: x (M, k) points, c (M, m + 1) ascending coefficients."""
    out = c[:, -1:] + 0.0 * x
    for i in range(2, c.shape[1] + 1):
        out = c[:, -i:-i + 1 or None] + out * x
    return out


def max_abs_velocity_all(c: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(K, n) per interval and joint, max over [0, T_k] of |dq/dt| (rad/s), exact: endpoints and the real roots
    of d2q/dt2 = 0 (a cubic) inside the interval; ``c`` (6, K, n) coefficients, ``T`` (K,) s."""
    K, n = c.shape[1], c.shape[2]
    rows = c.reshape(6, K * n).T  # (M, 6)
    d1 = rows[:, 1:] * np.arange(1.0, 6.0)  # ascending powers of dq/dt
    d2 = d1[:, 1:] * np.arange(1.0, 5.0)
    Tr = np.repeat(np.asarray(T, dtype=float), n)
    roots = np.where(np.any(d2[:, 1:] != 0, axis=1, keepdims=True), _roots_inside(d2, Tr), np.nan)
    taus = np.concatenate([np.zeros((K * n, 1)), Tr[:, None], roots], axis=1)
    vals = np.abs(_polyval(np.nan_to_num(taus, nan=0.0), d1))  # a NaN slot is re-read at tau = 0
    return vals.max(axis=1).reshape(K, n)


def position_range_all(c: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K, n) each, per interval and joint, the exact (min, max) of q over [0, T_k] (rad): endpoints and the real
    roots of dq/dt (a quartic) inside; ``c`` (6, K, n), ``T`` (K,) s."""
    K, n = c.shape[1], c.shape[2]
    rows = c.reshape(6, K * n).T
    d1 = rows[:, 1:] * np.arange(1.0, 6.0)
    Tr = np.repeat(np.asarray(T, dtype=float), n)
    roots = np.where(np.any(d1[:, 1:] != 0, axis=1, keepdims=True), _roots_inside(d1, Tr), np.nan)
    taus = np.concatenate([np.zeros((K * n, 1)), Tr[:, None], roots], axis=1)
    vals = _polyval(np.nan_to_num(taus, nan=0.0), rows)
    return vals.min(axis=1).reshape(K, n), vals.max(axis=1).reshape(K, n)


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
    out[near[T[near] <= 0]] = np.inf
    near = near[T[near] > 0]
    if near.size:
        lo, hi = position_range_all(c[:, near, :], T[near])
        out[near] = np.maximum(np.maximum((lower - lo).max(axis=1), (hi - upper).max(axis=1)), 0.0)
    return out
