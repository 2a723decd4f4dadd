"""The body rotations of mass-spring trajectories, compiled (numba): what the tumble, shuffle and
crawl tasks read of every frame of a motion on the numba backend.

:class:`CompiledKinematics` is :class:`bsr_gym.sim.mass_spring.Kinematics` (numpy's SVD Kabsch fit,
scipy's rotation vectors) as scalar loops: a 3 x 3 scaled Newton polar decomposition per frame,
the SVD only where the covariance is reflected or flat; equal to numpy's to 1e-12 (tested), about
ten times faster (671 frames: 0.25 ms against 2.2 ms; rotation steps 0.06 ms against 0.8 ms).
"""
from __future__ import annotations

import numpy as np

from bsr_gym.compiled import njit


@njit(cache=True, error_model="numpy")
def _det3(a):
    return (a[0, 0] * (a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]) - a[0, 1] * (a[1, 0] * a[2, 2] - a[1, 2] * a[2, 0])
            + a[0, 2] * (a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]))


@njit(cache=True, error_model="numpy")
def _inverse_transpose3(a, out):
    """``inv(a).T`` of a 3 x 3 matrix: its cofactors over its determinant."""
    det = _det3(a)
    for i in range(3):
        for j in range(3):
            i1, i2, j1, j2 = (i + 1) % 3, (i + 2) % 3, (j + 1) % 3, (j + 2) % 3
            out[i, j] = (a[i1, j1] * a[i2, j2] - a[i1, j2] * a[i2, j1]) / det


@njit(cache=True, error_model="numpy")
def _square_sum3(a):
    total = 0.0
    for i in range(3):
        for j in range(3):
            total += a[i, j] * a[i, j]
    return total


@njit(cache=True, error_model="numpy")
def _fit_rotations(positions, rest, out):
    """Kabsch fit of ``rest`` (P, 3, centred) onto each frame of ``positions`` (n, P, 3), into
    ``out`` (n, 3, 3), as :func:`bsr_gym.sim.mass_spring.body_rotations`: the rotation is the
    transposed orthogonal polar factor of the covariance H (scaled Newton iteration, quadratic
    convergence); frames where H is not a proper rotation times a stretch (det H <= 0: reflected or
    flat) take the SVD with the reflection removed, as body_rotations does; frames with a position
    not finite give NaN (numpy's SVD raises there)."""
    n_masses = positions.shape[1]
    h = np.empty((3, 3))
    inverse_t = np.empty((3, 3))
    for f in range(positions.shape[0]):
        for j in range(3):
            centre = 0.0
            for p in range(n_masses):
                centre += positions[f, p, j]
            centre /= n_masses
            for i in range(3):
                total = 0.0
                for p in range(n_masses):
                    total += rest[p, i] * (positions[f, p, j] - centre)
                h[i, j] = total
        det = _det3(h)
        if not np.isfinite(det):  # a position not finite: no rotation to fit (NaN, which the senses read as 0)
            out[f] = np.nan
        elif det > 0.0:
            x = h.copy()
            for _ in range(100):
                _inverse_transpose3(x, inverse_t)
                scale = np.sqrt(np.sqrt(_square_sum3(inverse_t) / _square_sum3(x)))
                change = 0.0
                for i in range(3):
                    for j in range(3):
                        value = 0.5 * (scale * x[i, j] + inverse_t[i, j] / scale)
                        change = max(change, abs(value - x[i, j]))
                        x[i, j] = value
                if change < 1e-15:
                    break
            for i in range(3):
                for j in range(3):
                    out[f, i, j] = x[j, i]
        else:
            u, _, vt = np.linalg.svd(h)
            if np.linalg.det(u @ vt) < 0.0:
                u[:, 2] = -u[:, 2]
            out[f] = (u @ vt).T


@njit(cache=True, error_model="numpy")
def _turns(rotations, out):
    """Rotation vectors of ``rotations[k + 1] @ rotations[k].T`` into ``out`` (n - 1, 3), by the
    quaternion route scipy's ``Rotation.from_matrix(...).as_rotvec()`` takes."""
    q = np.empty(4)
    m = np.empty((3, 3))
    for k in range(rotations.shape[0] - 1):
        for i in range(3):
            for j in range(3):
                m[i, j] = (rotations[k + 1, i, 0] * rotations[k, j, 0] + rotations[k + 1, i, 1] * rotations[k, j, 1]
                           + rotations[k + 1, i, 2] * rotations[k, j, 2])
        trace = m[0, 0] + m[1, 1] + m[2, 2]
        choice, best = 3, trace
        for i in range(3):
            if m[i, i] > best:
                choice, best = i, m[i, i]
        if choice == 3:
            q[0] = m[2, 1] - m[1, 2]
            q[1] = m[0, 2] - m[2, 0]
            q[2] = m[1, 0] - m[0, 1]
            q[3] = 1.0 + trace
        else:
            i = choice
            j = (i + 1) % 3
            third = (j + 1) % 3
            q[i] = 1.0 - trace + 2.0 * m[i, i]
            q[j] = m[j, i] + m[i, j]
            q[third] = m[third, i] + m[i, third]
            q[3] = m[third, j] - m[j, third]
        norm = np.sqrt((q * q).sum())
        if q[3] < 0.0:
            norm = -norm
        for i in range(4):
            q[i] /= norm
        sine = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2])
        angle = 2.0 * np.arctan2(sine, q[3])
        if angle <= 1e-3:
            factor = 2.0 + angle * angle / 12.0 + 7.0 * angle ** 4 / 2880.0
        else:
            factor = angle / np.sin(angle / 2.0)
        for i in range(3):
            out[k, i] = factor * q[i]


@njit(cache=True, error_model="numpy")
def read_mass_spring_senses(positions, previous, rest, weights, inv_dt, radius, side, scale, rotation, out):
    """:meth:`bsr_gym.sim.senses.MassSpringSenses.read` in one compiled pass (``rest``: the rest
    shape centred; ``rotation`` a (1, 3, 3) buffer): Mr. Jello's twin reads it every control step."""
    n = positions.shape[0]
    com = np.zeros(3)
    com_velocity = np.zeros(3)
    for m in range(n):
        for a in range(3):
            com[a] += weights[m] * positions[m, a]
            com_velocity[a] += weights[m] * (positions[m, a] - previous[m, a]) * inv_dt
    _fit_rotations(positions.reshape((1, n, 3)), rest, rotation)
    out[0] = com[2] - side
    for a in range(3):
        out[1 + a] = com_velocity[a]
        out[4 + a] = rotation[0, a, 2]
    for m in range(n):
        for a in range(3):
            out[7 + 3 * m + a] = positions[m, a] - com[a]
            out[7 + 3 * n + 3 * m + a] = (positions[m, a] - previous[m, a]) * inv_dt
        out[7 + 6 * n + m] = 1.0 if positions[m, 2] - radius < 0.002 else -1.0
    for k in range(out.shape[0]):
        value = out[k] * scale[k]
        if np.isnan(value):
            value = 0.0
        out[k] = min(max(value, -1.0), 1.0)


class CompiledKinematics:
    """:class:`bsr_gym.sim.mass_spring.Kinematics` in compiled loops (a 3 x 3 polar decomposition
    per frame instead of numpy's SVD): the same rotations to about 1e-15, several times faster."""

    @staticmethod
    def rotations(positions: np.ndarray, reference: np.ndarray) -> np.ndarray:
        out = np.empty((len(positions), 3, 3))
        _fit_rotations(np.ascontiguousarray(positions), np.asarray(reference, float) - np.mean(reference, axis=0), out)
        return out

    @staticmethod
    def rotation_steps(rotations: np.ndarray) -> np.ndarray:
        out = np.empty((max(len(rotations) - 1, 0), 3))
        _turns(np.ascontiguousarray(rotations), out)
        return out
