"""Actuator dead-zone D_δ (thesis eq 2.1) and its right inverse D̂_δ (eq 2.2).

Both are vectorised over numpy arrays and broadcast ``delta`` against ``u`` so a batch of
simulations may carry one δ each.
"""

from __future__ import annotations

import numpy as np


def dead_zone(u, delta):
    """D_δ(u) = u − δ for u > δ, 0 for |u| ≤ δ, u + δ for u < −δ (eq 2.1)."""
    u = np.asarray(u, dtype=float)
    # u − clip(u, −δ, δ) is exactly eq 2.1: u − δ, 0, u + δ on the three pieces.
    # (minimum/maximum: np.clip's Python wrapper costs more than the arithmetic here.)
    return u - np.minimum(np.maximum(u, -delta), delta)


def dead_zone_inverse(u_hat, delta):
    """Right inverse D̂_δ(û) = û + δ sign(û) (eq 2.2), so D_δ(D̂_δ(û)) = û for δ ≥ 0 (eq 2.4)."""
    u_hat = np.asarray(u_hat, dtype=float)
    return u_hat + delta * np.sign(u_hat)
