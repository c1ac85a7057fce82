"""Subspace identification from input–output data: CL-MOESP (Appendix B) and PO-MOESP.

Pure numpy/scipy (QR + SVD), no ROS, no files. The model identified is

    x(k+1) = A x(k) + B u(k),   y(k) = C x(k) + D u(k) + v(k)

with u the input the plant actually received (here the applied input D_δ(u_cmd)), y the
measured outputs (p of them) and v white measurement noise.

Notation (the thesis's, Appendix B): k block rows, ℓ = p outputs, m inputs, block Hankel
matrices ``X_{i,N}`` of k block rows and N columns; "past" = ``X_{1,N}`` and "future" =
``X_{k+1,N}``. The data equation of the plant, whatever the controller, is

    Y_f = Γ_k X_f + H_k U_f + V_f,

Γ_k the extended observability matrix and H_k the block-Toeplitz matrix of the Markov
parameters (D, CB, CAB, …).

Which equations are followed
----------------------------
The printed Appendix B is garbled in its QR step (the L-block layout of step 1 did not survive
the typesetting: the right-hand side lists L11…L55 without their positions, and step 2 mixes
the names of the blocks), so this module implements the published method it summarises — the
closed-loop MOESP of the Verhaegen / ORT family (Verhaegen 1993, "Application of a subspace
model identification technique to identify LTI systems operating in closed-loop",
Automatica 29(4); Verhaegen & Verdult 2007, *Filtering and System Identification*, §9.6 and
§10; Oku 2008 for the one-shot-QR CL-MOESP the thesis cites) in this standard form:

1. One LQ (= QR of the transpose) factorisation of the stacked data

       [ W ; U_f ; Y_f ] = [ L_W 0 0 ; L_4 L_UU 0 ; L_5 L_YU L_YY ] [ Q_1 ; Q_2 ; Q_3 ],

   with the instrument W = [ R_f ; R_p ; U_p ; Y_p ]: the future *external excitation* r¹
   (uncorrelated with the noise by construction) and the past r, u, y (uncorrelated with
   the future white noise). ``L_4 Q_1 = U_f Π_W`` and ``L_5 Q_1 = Y_f Π_W`` are the projections
   of U_f, Y_f on the instrument, so V_f drops out (V_f Wᵀ/N → 0) although U_f is correlated
   with V_f through the feedback: ``L_5 = Γ_k X̂ + H_k L_4``.
2. Appendix B step 2 with these blocks: L_3 := the past-instrument rows of L_W (R_p, U_p, Y_p),
   P := L_3 − L_3 L_4ᵀ (L_4 L_4ᵀ)⁻¹ L_4 (the past instrument with the projected future input
   removed) and Υ^½ = L_5 Pᵀ (P Pᵀ)^{−½}. As P L_4ᵀ = 0, Υ^½ = Γ_k X̂ Pᵀ(PPᵀ)^{−½}: its
   column space is that of Γ_k. (Pᵀ(PPᵀ)^{−½} is computed from the SVD of P, rank-revealing.)
3. SVD Υ^½ = [U U⊥] diag(Σ, Σ̃) [V V⊥]ᵀ; the n dominant singular values give the order.
4. Â = U(1:(k−1)ℓ,:)† U(ℓ+1:kℓ,:), Ĉ = U(1:ℓ,:) (shift invariance, step 4), and (B̂, D̂) from
   U⊥ᵀ H_k = U⊥ᵀ L_5 L_4ᵀ (L_4 L_4ᵀ)⁻¹ = [β_1 … β_k] with U⊥ᵀ = [α_1 … α_k]: block column j
   reads β_j = α_j D + [α_{j+1} … α_k] U(1:(k−j)ℓ,:) B, one linear least-squares problem in
   (D, B) — the equation of step 4 written column by column (Verhaegen 1994, "Identification
   of the deterministic part of MIMO state space models given in innovations form", eq 27).

PO-MOESP (open loop, Verhaegen 1994 / Verhaegen & Verdult 2007 §9.6.1) is the same routine with
the future *input* as its own instrument, W = [ U_f ; U_p ; Y_p ]: then L_4 Q_1 = U_f and step 2
reduces to the classical range of L_32. In open loop that is consistent; in closed loop U_f is
correlated with V_f through the controller, so PO-MOESP is biased there — CL-MOESP is not.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg


class IdentificationError(ValueError):
    """Data that cannot give a model (too short, not exciting, order above the data's rank)."""


@dataclass(frozen=True)
class SubspaceModel:
    """An identified discrete model and what the SVD showed."""

    A: np.ndarray                  # (n, n)
    B: np.ndarray                  # (n, m)
    C: np.ndarray                  # (p, n)
    D: np.ndarray                  # (p, m)
    singular_values: np.ndarray    # of Υ^½ (kℓ of them, or fewer when the data has fewer columns)
    order: int
    block_rows: int
    method: str                    # "cl-moesp" or "po-moesp"
    columns: int                   # N, the columns of the Hankel matrices
    extra: dict = field(default_factory=dict)

    @property
    def eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)


def _as_2d(x, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2:
        raise IdentificationError(f"{name}: expected samples x channels, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise IdentificationError(f"{name}: contains NaN or infinite samples")
    return x


def block_hankel(x: np.ndarray, first: int, rows: int, cols: int) -> np.ndarray:
    """``X_{first,cols}`` with ``rows`` block rows of the (T, d) signal x (0-based ``first``)."""
    T, d = x.shape
    if first + rows + cols - 1 > T:
        raise IdentificationError(f"{T} samples are too few for {rows} block rows and {cols} columns")
    out = np.empty((rows * d, cols))
    for i in range(rows):
        out[i * d:(i + 1) * d] = x[first + i:first + i + cols].T
    return out


def _range_basis(M: np.ndarray, rtol: float = 1e-10) -> np.ndarray:
    """Orthonormal basis (as rows) of the row space of M: Vᵣᵀ of the rank-revealing SVD."""
    if M.size == 0:
        return np.zeros((0, M.shape[1]))
    _, s, vt = np.linalg.svd(M, full_matrices=False)
    rank = int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0 else 0
    return vt[:rank]


def _subspace(future_instrument: np.ndarray, past: np.ndarray, Uf: np.ndarray, Yf: np.ndarray,
              order: int, k: int, p: int, m: int, method: str, feedthrough: bool) -> SubspaceModel:
    """Steps 1–4 of the module docstring with instrument W = [future_instrument; past]."""
    N = Uf.shape[1]
    W = np.vstack([future_instrument, past])
    nW, nU = W.shape[0], Uf.shape[0]
    stacked = np.vstack([W, Uf, Yf])
    if N < stacked.shape[0]:
        raise IdentificationError(
            f"too short for {k} block rows: the Hankel matrices have {N} columns but need at least "
            f"{stacked.shape[0]} (record longer or use fewer block rows)")
    # Step 1: LQ factorisation = transpose of the economy QR of the transpose (scaled by √N).
    R = scipy.linalg.qr(stacked.T / np.sqrt(N), mode="r", check_finite=False)[0]
    L = R[:stacked.shape[0]].T
    LW = L[:nW, :nW]
    L4 = L[nW:nW + nU, :nW]          # U_f Π_W in Q_1 coordinates
    L5 = L[nW + nU:, :nW]            # Y_f Π_W
    L3 = LW[future_instrument.shape[0]:]   # past instrument rows
    scale = np.linalg.norm(L4)
    if scale == 0.0 or np.linalg.matrix_rank(L4, tol=1e-9 * scale) < nU:
        raise IdentificationError(
            "the future input is not excited through the instrument (projected U_f is rank deficient): "
            "is there an excitation, and does it reach the plant input?")
    # Step 2: P = L3 Π⊥(L4), Υ^½ = L5 Pᵀ(PPᵀ)^{-1/2} = L5 Vᵣ Uᵣᵀ  (P = Uᵣ Sᵣ Vᵣᵀ).
    L4_basis = _range_basis(L4)
    P = L3 - (L3 @ L4_basis.T) @ L4_basis
    Up, sp, Vpt = np.linalg.svd(P, full_matrices=False)
    rank_p = int(np.sum(sp > 1e-10 * sp[0])) if sp.size and sp[0] > 0 else 0
    upsilon = (L5 @ Vpt[:rank_p].T) @ Up[:, :rank_p].T
    # Step 3: SVD.
    U_all, s, _ = np.linalg.svd(upsilon, full_matrices=True)
    kl = k * p
    if order < 1:
        raise IdentificationError(f"order {order}: must be at least 1")
    if order >= kl:
        raise IdentificationError(f"order {order} needs more block rows: k ℓ = {k} x {p} = {kl} must exceed it")
    significant = int(np.sum(s > 1e-9 * s[0])) if s.size and s[0] > 0 else 0
    if order > significant:
        raise IdentificationError(
            f"order {order} is above the rank of the data: only {significant} singular values are non-zero "
            f"(largest {s[0]:.3g})" if s.size else f"order {order}: the data has no singular values")
    Un = U_all[:, :order]
    Uperp = U_all[:, order:]
    # Step 4: A, C by shift invariance.
    A = np.linalg.lstsq(Un[:kl - p], Un[p:], rcond=None)[0]
    C = Un[:p].copy()
    # (B, D): β = U⊥ᵀ L5 L4ᵀ(L4 L4ᵀ)⁻¹ = U⊥ᵀ H_k.
    H_hat = np.linalg.lstsq(L4.T, L5.T, rcond=None)[0].T          # L5 L4ᵀ (L4 L4ᵀ)⁻¹, (kℓ, km)
    beta = Uperp.T @ H_hat
    rows, rhs = [], []
    for j in range(k):
        alpha_j = Uperp[j * p:(j + 1) * p].T                       # (kℓ−n, ℓ)
        tail = Uperp[(j + 1) * p:].T @ Un[:(k - j - 1) * p]        # Σ_{i>j} α_i Γ_{i−j}, (kℓ−n, n)
        rows.append(np.hstack([alpha_j, tail]) if feedthrough else tail)
        rhs.append(beta[:, j * m:(j + 1) * m])
    theta = np.linalg.lstsq(np.vstack(rows), np.vstack(rhs), rcond=None)[0]
    if feedthrough:
        D, B = theta[:p], theta[p:]
    else:
        D, B = np.zeros((p, m)), theta
    return SubspaceModel(A=A, B=B, C=C, D=D, singular_values=s, order=order, block_rows=k, method=method,
                         columns=N)


def _check_lengths(*signals: np.ndarray) -> int:
    lengths = {len(s) for s in signals}
    if len(lengths) != 1:
        raise IdentificationError(f"signals of different lengths: {sorted(lengths)}")
    return lengths.pop()


def _columns(T: int, k: int) -> int:
    if k < 1:
        raise IdentificationError(f"block rows {k}: must be at least 1")
    N = T - 2 * k + 1
    if N < 1:
        raise IdentificationError(f"too short for {k} block rows: {T} samples, need more than {2 * k}")
    return N


def cl_moesp(r, u, y, order: int, block_rows: int, feedthrough: bool = True) -> SubspaceModel:
    """Closed-loop MOESP: r the external excitation (instrument), u the plant input, y its outputs.

    Arrays are (samples,) or (samples, channels), sampled at the same instants. Returns the
    model and the singular values of Υ^½ (order selection). Raises :class:`IdentificationError`
    for data too short for ``block_rows``, an excitation that does not reach u, or an order
    above the data's rank. ``feedthrough=False`` fixes D = 0.
    """
    r, u, y = _as_2d(r, "r"), _as_2d(u, "u"), _as_2d(y, "y")
    T = _check_lengths(r, u, y)
    k = int(block_rows)
    N = _columns(T, k)
    if not np.any(r):
        raise IdentificationError("the excitation r is zero everywhere: CL-MOESP needs an external excitation")
    Rp, Rf = block_hankel(r, 0, k, N), block_hankel(r, k, k, N)
    Up, Uf = block_hankel(u, 0, k, N), block_hankel(u, k, k, N)
    Yp, Yf = block_hankel(y, 0, k, N), block_hankel(y, k, k, N)
    return _subspace(Rf, np.vstack([Rp, Up, Yp]), Uf, Yf, int(order), k, y.shape[1], u.shape[1],
                     "cl-moesp", feedthrough)


def po_moesp(u, y, order: int, block_rows: int, feedthrough: bool = True) -> SubspaceModel:
    """Open-loop PO-MOESP (past inputs and outputs as instrument; the future input instruments
    itself). Consistent in open loop, biased in closed loop."""
    u, y = _as_2d(u, "u"), _as_2d(y, "y")
    T = _check_lengths(u, y)
    k = int(block_rows)
    N = _columns(T, k)
    Up, Uf = block_hankel(u, 0, k, N), block_hankel(u, k, k, N)
    Yp, Yf = block_hankel(y, 0, k, N), block_hankel(y, k, k, N)
    return _subspace(Uf, np.vstack([Up, Yp]), Uf, Yf, int(order), k, y.shape[1], u.shape[1], "po-moesp",
                     feedthrough)


# -- validation ------------------------------------------------------------------------------------

def simulate_model(A, B, C, D, u, x0=None) -> np.ndarray:
    """y(k) of x(k+1) = A x + B u, y = C x + D u from x0 (zeros); u (T,) or (T, m) → (T, p)."""
    A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C, D))
    u = _as_2d(u, "u")
    x = np.zeros(A.shape[0]) if x0 is None else np.asarray(x0, float)
    y = np.empty((len(u), C.shape[0]))
    for t in range(len(u)):
        y[t] = C @ x + D @ u[t]
        x = A @ x + B @ u[t]
    return y


def windowed_simulation(model: SubspaceModel, u, y, horizon: int) -> np.ndarray:
    """ŷ of the model simulated from the input alone over consecutive windows of ``horizon``
    samples, each window's initial state fitted to its measured y by least squares.

    An inverted pendulum has an unstable pole, so one simulation over minutes diverges for any
    model error; windows of a few seconds keep the test of the input–output map meaningful.
    """
    u, y = _as_2d(u, "u"), _as_2d(y, "y")
    A, B, C, D = model.A, model.B, model.C, model.D
    n, p = A.shape[0], C.shape[0]
    out = np.empty_like(y)
    for start in range(0, len(u), horizon):
        seg_u, seg_y = u[start:start + horizon], y[start:start + horizon]
        T = len(seg_u)
        forced = simulate_model(A, B, C, D, seg_u)
        obs = np.empty((T * p, n))
        power = np.eye(n)
        for t in range(T):
            obs[t * p:(t + 1) * p] = C @ power
            power = A @ power
        x0 = np.linalg.lstsq(obs, (seg_y - forced).reshape(-1), rcond=None)[0]
        out[start:start + T] = forced + (obs @ x0).reshape(T, p)
    return out


def vaf(y, y_hat) -> np.ndarray:
    """Variance accounted for, per output, in percent: max(0, 1 − var(y − ŷ)/var(y)) · 100."""
    y, y_hat = _as_2d(y, "y"), _as_2d(y_hat, "y_hat")
    den = np.var(y, axis=0)
    num = np.var(y - y_hat, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        value = np.where(den > 0, 1.0 - num / den, 0.0)
    return np.maximum(0.0, value) * 100.0


def match_eigenvalues(estimated, true) -> tuple[np.ndarray, np.ndarray]:
    """Pair estimated with true eigenvalues (minimum total distance); returns (est, true) reordered
    as the true ones sorted by descending modulus."""
    from scipy.optimize import linear_sum_assignment

    est, tru = np.asarray(estimated, complex), np.asarray(true, complex)
    order = np.argsort(-np.abs(tru), kind="stable")
    tru = tru[order]
    cost = np.abs(est[:, None] - tru[None, :])
    rows, cols = linear_sum_assignment(cost)
    paired = np.empty(len(tru), complex)
    paired[cols] = est[rows]
    return paired, tru


def frequency_response(A, B, C, D, frequencies_hz, sample_time: float) -> np.ndarray:
    """G(e^{jωTs}) of a discrete model, shape (len(f), p, m)."""
    A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C, D))
    n = A.shape[0]
    out = []
    for f in np.atleast_1d(frequencies_hz):
        z = np.exp(2j * np.pi * f * sample_time)
        out.append(C @ np.linalg.solve(z * np.eye(n) - A, B) + D)
    return np.array(out)


__all__ = ["IdentificationError", "SubspaceModel", "block_hankel", "cl_moesp", "po_moesp", "simulate_model",
           "windowed_simulation", "vaf", "match_eigenvalues", "frequency_response"]
