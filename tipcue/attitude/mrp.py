"""Attitude parameterizations: modified Rodrigues parameters (MRPs) and quaternions.

Conventions (Schaub & Junkins, *Analytical Mechanics of Space Systems*)
-----------------------------------------------------------------------
* ``sigma_XY`` is the MRP of frame X relative to frame Y; its direction cosine matrix ``[XY]``
  maps Y components to X components: ``v_X = [XY] v_Y``.
* Quaternions are scalar-first ``(q0, q1, q2, q3)``. ``q_BN`` is the Euler-parameter set of B
  relative to N, which is exactly MuJoCo's ball-joint quaternion: MuJoCo's rotation matrix
  ``R(q_BN)`` maps body components to world components, ``R(q_BN) = [NB] = [BN]^T``.
* ``q_BN = q_RN (x) q_BR`` with the Hamilton product ``(x)``, so ``q_BR = conj(q_RN) (x) q_BN``.
* The MRP of a quaternion is ``sigma = q_vec / (1 + q0)``; functions here return the *short* set
  (``|sigma| <= 1``, principal angle <= 180 deg) unless they say otherwise. Any finite MRP is a
  valid attitude as input (``|sigma| > 1`` is the long-way "shadow" description of a rotation).
* The principal rotation angle of ``sigma`` is ``4 atan(|sigma|)``.

All functions are vectorized over leading axes; the last axis holds the components.
"""

from __future__ import annotations

import numpy as np

from ._kernels import dcm_NB_of_quats


def _last3(x, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape[-1:] != (3,):
        raise ValueError(f"{name} must have a last axis of length 3, got shape {a.shape}")
    return a


def mrp_to_quat(sigma) -> np.ndarray:
    """Unit quaternion ``[..., 4]`` (scalar first, scalar part >= 0) of MRPs ``sigma [..., 3]``.

    A shadow-set MRP (``|sigma| > 1``) is first switched to the short set ``-sigma / |sigma|^2``
    (the same attitude), which keeps the conversion exact for very large ``|sigma|``.
    """
    s = _last3(sigma, "sigma")
    s2 = np.sum(s * s, axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(s2 > 1.0, -s / s2, s)
    s2 = np.sum(s * s, axis=-1, keepdims=True)
    q = np.empty(s.shape[:-1] + (4,))
    q[..., :1] = (1.0 - s2) / (1.0 + s2)
    q[..., 1:] = 2.0 * s / (1.0 + s2)
    return q


def quat_to_mrp(q) -> np.ndarray:
    """Short-set MRP ``[..., 3]`` (``|sigma| <= 1``) of quaternions ``q [..., 4]`` (need not be unit)."""
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (4,):
        raise ValueError(f"q must have a last axis of length 4, got shape {q.shape}")
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    q = np.where(q[..., :1] < 0.0, -q, q)
    return q[..., 1:] / (1.0 + q[..., :1])


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton product ``a (x) b`` of scalar-first quaternions (``R(a (x) b) = R(a) R(b)``)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a0, av = a[..., :1], a[..., 1:]
    b0, bv = b[..., :1], b[..., 1:]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., :1] = a0 * b0 - np.sum(av * bv, axis=-1, keepdims=True)
    out[..., 1:] = a0 * bv + b0 * av + cross(av, bv)
    return out


def quat_conjugate(q) -> np.ndarray:
    """Conjugate (inverse rotation) of scalar-first quaternions."""
    q = np.array(q, dtype=float)
    q[..., 1:] *= -1.0
    return q


def quat_to_dcm_NB(q) -> np.ndarray:
    """MuJoCo's rotation matrix ``R(q) = [NB]`` ``[..., 3, 3]``: body components to world components
    (of the normalised quaternion; the flight software's own function, compiled)."""
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (4,):
        raise ValueError(f"quaternions must be arrays [..., 4], got shape {q.shape}")
    flat = np.ascontiguousarray(q.reshape(-1, 4))
    out = np.empty((flat.shape[0], 3, 3))
    dcm_NB_of_quats(flat, out)
    return out.reshape(q.shape[:-1] + (3, 3))


def mrp_to_dcm(sigma) -> np.ndarray:
    """DCM ``[XY]`` ``[..., 3, 3]`` of ``sigma_XY`` (maps Y components to X components)."""
    s = _last3(sigma, "sigma")
    s2 = np.sum(s * s, axis=-1)[..., None, None]
    sx = skew(s)
    eye = np.eye(3)
    return eye + (8.0 * sx @ sx - 4.0 * (1.0 - s2) * sx) / (1.0 + s2) ** 2


def dcm_to_mrp(dcm) -> np.ndarray:
    """Short-set MRP of a DCM ``[XY]`` (Shepperd's method for the quaternion, then MRP)."""
    c = np.asarray(dcm, dtype=float)
    if c.shape[-2:] != (3, 3):
        raise ValueError(f"dcm must have trailing shape (3, 3), got {c.shape}")
    tr = np.trace(c, axis1=-2, axis2=-1)
    # Euler parameters of [XY]; the DCM is the transpose of the active rotation, hence the signs.
    b2 = np.stack(
        [
            (1.0 + tr) / 4.0,
            (1.0 + 2.0 * c[..., 0, 0] - tr) / 4.0,
            (1.0 + 2.0 * c[..., 1, 1] - tr) / 4.0,
            (1.0 + 2.0 * c[..., 2, 2] - tr) / 4.0,
        ],
        axis=-1,
    )
    i = np.argmax(b2, axis=-1)
    bi = np.sqrt(np.take_along_axis(b2, i[..., None], axis=-1))[..., 0]
    q = np.empty(c.shape[:-2] + (4,))
    c23, c32 = c[..., 1, 2], c[..., 2, 1]
    c31, c13 = c[..., 2, 0], c[..., 0, 2]
    c12, c21 = c[..., 0, 1], c[..., 1, 0]
    cand = [
        np.stack([bi, (c23 - c32) / (4 * bi), (c31 - c13) / (4 * bi), (c12 - c21) / (4 * bi)], -1),
        np.stack([(c23 - c32) / (4 * bi), bi, (c12 + c21) / (4 * bi), (c31 + c13) / (4 * bi)], -1),
        np.stack([(c31 - c13) / (4 * bi), (c12 + c21) / (4 * bi), bi, (c23 + c32) / (4 * bi)], -1),
        np.stack([(c12 - c21) / (4 * bi), (c31 + c13) / (4 * bi), (c23 + c32) / (4 * bi), bi], -1),
    ]
    for k in range(4):  # bi >= 1/2 is the largest Euler parameter: no division by ~0
        q = np.where((i == k)[..., None], cand[k], q)
    return quat_to_mrp(q)


def mrp_subtract(sigma_BN, sigma_RN) -> np.ndarray:
    """Short-set ``sigma_BR`` from ``sigma_BN`` and ``sigma_RN`` (via quaternions, no singularity)."""
    q_bn = mrp_to_quat(sigma_BN)
    q_rn = mrp_to_quat(sigma_RN)
    return quat_to_mrp(quat_multiply(quat_conjugate(q_rn), q_bn))


def mrp_shadow(sigma) -> np.ndarray:
    """The shadow set ``-sigma / |sigma|^2`` (same attitude, the other way round)."""
    s = _last3(sigma, "sigma")
    return -s / np.sum(s * s, axis=-1, keepdims=True)


def principal_angle_rad(sigma) -> np.ndarray:
    """Principal rotation angle ``4 atan(|sigma|)`` [rad] (in [0, pi] for a short-set MRP)."""
    s = _last3(sigma, "sigma")
    return 4.0 * np.arctan(np.linalg.norm(s, axis=-1))


def cross(a, b) -> np.ndarray:
    """``a x b`` over the last axis (the same arithmetic as ``np.cross``, without its overhead)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def skew(v) -> np.ndarray:
    """Cross-product matrix ``[v x]`` ``[..., 3, 3]``."""
    v = _last3(v, "v")
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def mrp_B_matrix(sigma) -> np.ndarray:
    """The MRP kinematics matrix ``[B(sigma)]``: ``d(sigma)/dt = 1/4 [B(sigma)] omega``."""
    s = _last3(sigma, "sigma")
    s2 = np.sum(s * s, axis=-1)[..., None, None]
    return (1.0 - s2) * np.eye(3) + 2.0 * skew(s) + 2.0 * s[..., :, None] * s[..., None, :]
