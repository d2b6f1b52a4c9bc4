"""Cameras and point sets shared by the models, plane, vanishing and triangulation tests (no tests here)."""

from __future__ import annotations

import numpy as np


def rotation(rvec) -> np.ndarray:
    """Rodrigues' formula, written out (independent of camgeom and of cv2)."""
    r = np.asarray(rvec, dtype=float)
    theta = np.linalg.norm(r)
    if theta == 0:
        return np.eye(3)
    k = r / theta
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * kx + (1 - np.cos(theta)) * kx @ kx


def look_at(centre, target, up=(0.3, 0.1, 1.0)):
    """cam_from_world (R, t) of a camera at centre looking at target (camera Z towards target)."""
    centre = np.asarray(centre, float)
    z = np.asarray(target, float) - centre
    z /= np.linalg.norm(z)
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ centre


def K(f=800.0, cx=320.0, cy=240.0, fy=None, skew=0.0):
    return np.array([[f, skew, cx], [0.0, f if fy is None else fy, cy], [0.0, 0.0, 1.0]])


def P(Kmat, R, t):
    return Kmat @ np.hstack([R, np.reshape(t, (3, 1))])


def project(Pmat, X):
    h = np.hstack([X, np.ones((len(X), 1))]) @ Pmat.T
    return h[:, :2] / h[:, 2:]
