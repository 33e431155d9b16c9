r"""Zeroth-order semi-discretization of linear delay differential equations.

This module computes the stability of linear, autonomous delay differential
equations (DDEs) with a single point delay

.. math::

    \dot z(t) = A\, z(t) + B\, y(t - \tau), \qquad y = z_{[0:m]},

where ``z`` has ``n`` components, ``A`` is ``n x n``, ``B`` is ``n x m`` and
the delayed quantity ``y`` consists of the first ``m = B.shape[1] <= n``
components of the state (in the drill-string model ``z = [y, y']``,
``n = 2 m``, but nothing here relies on that layout).

Method
------
The zeroth-order semi-discretization of Insperger & Stepan uses the step
``h = tau / (p + 1/2)`` with an integer ``p >= 1``.  On ``[t_i, t_{i+1})`` the
delayed term is frozen at ``y_{i-p} = y(t_{i-p})`` (``t - tau`` lies in
``[t_{i-p-1/2}, t_{i-p+1/2})``, so this is a mid-point rule) and the remaining
linear ODE is solved exactly:

.. math::

    z_{i+1} = P\, z_i + R\, y_{i-p}, \qquad
    P = e^{A h}, \qquad R = \Big(\int_0^h e^{A s}\,ds\Big) B .

``P`` and ``R`` are read off the augmented matrix exponential

.. math::

    \exp\!\Big(\begin{bmatrix} A & B \\ 0 & 0 \end{bmatrix} h\Big)
    = \begin{bmatrix} P & R \\ 0 & I \end{bmatrix},

so ``A`` is never inverted (it is singular in the drill-string model, which
has a rigid-body mode).  On the state
``w_i = (z_i, y_{i-1}, ..., y_{i-p})`` (dimension ``n + p m``) the map is
``w_{i+1} = G w_i`` with

.. math::

    G = \begin{bmatrix}
        P      & 0 & \cdots & 0 & R \\
        E      & 0 & \cdots & 0 & 0 \\
        0      & I &        &   & 0 \\
        \vdots &   & \ddots &   & \vdots \\
        0      & 0 & \cdots & I & 0
    \end{bmatrix}, \qquad E = [I_m \;\; 0_{m \times (n-m)}],

cf. Eqs. (47)-(48) and (77)-(79) of Insperger & Stepan (2002).  The
equilibrium is asymptotically stable iff every eigenvalue (characteristic
multiplier) of ``G`` lies inside the unit circle.  For autonomous systems the
multipliers approximate ``exp(lambda h)`` for the characteristic exponents
``lambda``; the error of the multipliers / exponents and of the stability
boundaries decreases like ``O(h^2)``, i.e. ``O(p^{-2})`` for a fixed delay
(the mid-point choice of ``tau = (p + 1/2) h`` is what makes the zeroth-order
scheme second order).

Low-rank compression
--------------------
Only ``B y`` enters the dynamics.  With a (thin, truncated) SVD
``B = U_s V^T`` of rank ``k`` (singular values below ``1e-12`` times the
largest are dropped) it suffices to store ``q = V^T y`` (``k`` numbers per
step).  The compressed map acts on ``(z_i, q_{i-1}, ..., q_{i-p})``:

.. math::

    z_{i+1} = P z_i + R_u q_{i-p}, \quad R_u = \Big(\int_0^h e^{A s} ds\Big) U_s,
    \quad q_i = V^T z_{i,[0:m]},

of dimension ``n + p k`` instead of ``n + p m``.  The compression map
``C w = (z, V^T y_{i-1}, ...)`` intertwines both maps (``G_c C = C G``) and is
injective on eigenvectors with nonzero eigenvalue, so the nonzero multipliers
of ``G`` and of the compressed map coincide (with multiplicity); only zero
multipliers are removed.  When ``B`` has full column rank ``k = m`` the
compressed map *is* ``G`` (``V = I`` is used, no SVD round-off).  For the
drill-string model ``B = b c^T`` has rank 1.

Deflation of a known multiplier
-------------------------------
If ``A[:, j] + B[:, j] = 0`` then ``z(t) = e_j`` (a constant shift of ``y_j``)
solves the DDE, and the discrete map has the exact multiplier 1 with
eigenvector ``e = (e_j, V^T e_j, ..., V^T e_j)`` (indeed
``P e_j + R e_j = e_j``).  With ``shift_invariant=j`` that multiplier is
removed exactly by the quotient map ``G_red = S G T``, where ``T`` inserts a
zero at coordinate ``j`` and ``S w = drop_j(w - w_j e)`` (``e_j = 1``).  In the
basis ``[e, T]`` the map is block upper-triangular with diagonal blocks
``[1]`` and ``G_red``, so ``eig(G_red)`` is ``eig(G)`` with one multiplier 1
removed.

References
----------
.. [1] T. Insperger and G. Stepan, "Semi-discretization method for delayed
   systems", International Journal for Numerical Methods in Engineering,
   55(5), 503-518, 2002 (Eqs. (47)-(48), (77)-(79)).
.. [2] T. Insperger and G. Stepan, *Semi-Discretization for Time-Delay
   Systems: Stability and Engineering Applications*, Applied Mathematical
   Sciences 178, Springer, New York, 2011.
"""

from __future__ import annotations

import numbers
from typing import Optional, Tuple

import numpy as np

__all__ = [
    "validate_system",
    "validate_batch",
    "step_matrices",
    "step_matrices_batch",
    "compress_delay_input",
    "semidiscretization_matrix",
    "compressed_map",
    "spectral_radius",
    "multipliers",
    "dominant_root",
    "spectral_radius_batch",
    "dominant_root_batch",
]

#: Singular values of ``B`` below ``RANK_RTOL * max(s)`` are dropped.
RANK_RTOL = 1e-12
#: ``|A[:, j] + B[:, j]|`` must not exceed ``SHIFT_RTOL * max(1, max|A|, max|B|)``.
SHIFT_RTOL = 1e-10
#: Default number of grid points processed at once by the batch functions.
DEFAULT_CHUNK = 512
#: Upper bound (bytes) for one stacked map array in the batch functions.
_CHUNK_BYTES = 64 * 2**20


# ---------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------
def _describe(x) -> str:
    """Short description of a value for error messages."""
    if isinstance(x, np.ndarray):
        return f"array of shape {x.shape}, dtype {x.dtype}"
    r = repr(x)
    return r if len(r) <= 60 else r[:57] + "..."


def _as_real_array(name: str, x, problems: list) -> Optional[np.ndarray]:
    """Convert ``x`` to a float ndarray or record a problem."""
    try:
        arr = np.asarray(x)
    except Exception as exc:  # pragma: no cover - exotic inputs
        problems.append(f"{name}: cannot be converted to an array ({exc})")
        return None
    if arr.dtype == bool or not (np.issubdtype(arr.dtype, np.integer)
                                 or np.issubdtype(arr.dtype, np.floating)):
        if np.iscomplexobj(arr):
            problems.append(f"{name}: got a complex array of shape {arr.shape}; "
                            "only real matrices are allowed")
        else:
            problems.append(f"{name}: got {_describe(x)}; a real numeric "
                            "array is required")
        return None
    return arr.astype(float, copy=False)


def _check_p(p, problems: list) -> Optional[int]:
    if isinstance(p, (bool, np.bool_)) or not isinstance(p, numbers.Integral):
        problems.append(f"p: got {_describe(p)} ({type(p).__name__}); an integer "
                        ">= 1 is required (bool and float are not accepted)")
        return None
    p = int(p)
    if p < 1:
        problems.append(f"p: got {p}; an integer >= 1 is required")
        return None
    return p


def _check_shift_index(j, m: Optional[int], problems: list) -> Optional[int]:
    if j is None:
        return None
    if isinstance(j, (bool, np.bool_)) or not isinstance(j, numbers.Integral):
        problems.append(f"shift_invariant: got {_describe(j)} "
                        f"({type(j).__name__}); None or an integer index into y "
                        "is required")
        return None
    j = int(j)
    if m is not None and not 0 <= j < m:
        problems.append(f"shift_invariant: got {j}; must index a delayed "
                        f"coordinate, 0 <= shift_invariant < m = {m}")
        return None
    return j


def _raise(problems: list, what: str) -> None:
    if problems:
        raise ValueError(f"invalid {what} ({len(problems)} problem"
                         f"{'s' if len(problems) > 1 else ''}):\n  - "
                         + "\n  - ".join(problems))


def validate_system(A, B, tau, p, shift_invariant=None):
    """Validate and normalise the data of one DDE ``z' = A z + B y(t - tau)``.

    All problems are collected and reported together in a single
    ``ValueError`` naming each argument, its value or shape and what is
    allowed.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Real, finite, square state matrix.
    B : array_like, shape (n, m)
        Real, finite delay input matrix with ``1 <= m <= n`` (the delayed
        quantity is ``y = z[:m]``).
    tau : float
        Delay, finite and ``> 0``.
    p : int
        Number of delay steps, an integer ``>= 1`` (``bool``/``float`` are
        rejected); the step is ``h = tau / (p + 1/2)``.
    shift_invariant : int or None, optional
        If given, it must satisfy ``0 <= shift_invariant < m`` (the invariance
        ``A[:, j] + B[:, j] == 0`` itself is checked by the functions that use
        it).

    Returns
    -------
    A : ndarray, shape (n, n), float
    B : ndarray, shape (n, m), float
    tau : float
    p : int
    shift_invariant : int or None
        Only returned if ``shift_invariant`` is not None.

    Raises
    ------
    ValueError
        Listing every problem found.
    """
    problems: list = []
    A_arr = _as_real_array("A", A, problems)
    B_arr = _as_real_array("B", B, problems)
    n = m = None
    if A_arr is not None:
        if A_arr.ndim != 2 or A_arr.shape[0] != A_arr.shape[1] or A_arr.shape[0] == 0:
            problems.append(f"A: got shape {A_arr.shape}; a non-empty square 2-D "
                            "array (n, n) is required")
        else:
            n = A_arr.shape[0]
        if A_arr.size and not np.all(np.isfinite(A_arr)):
            bad = int(np.count_nonzero(~np.isfinite(A_arr)))
            problems.append(f"A: contains {bad} non-finite entr"
                            f"{'y' if bad == 1 else 'ies'} (NaN/inf); all entries "
                            "must be finite")
    if B_arr is not None:
        if B_arr.ndim != 2:
            problems.append(f"B: got shape {B_arr.shape}; a 2-D array (n, m) is "
                            "required")
        else:
            m = B_arr.shape[1]
            if n is not None and B_arr.shape[0] != n:
                problems.append(f"B: got shape {B_arr.shape}; it must have "
                                f"n = {n} rows like A (shape {A_arr.shape})")
            rows = n if n is not None else B_arr.shape[0]
            if not 1 <= m <= rows:
                problems.append(f"B: got shape {B_arr.shape}; the number of "
                                f"delayed coordinates m = {m} must satisfy "
                                f"1 <= m <= n = {rows}")
                m = None
        if B_arr.size and not np.all(np.isfinite(B_arr)):
            bad = int(np.count_nonzero(~np.isfinite(B_arr)))
            problems.append(f"B: contains {bad} non-finite entr"
                            f"{'y' if bad == 1 else 'ies'} (NaN/inf); all entries "
                            "must be finite")
    tau_f = None
    if isinstance(tau, (bool, np.bool_)) or not isinstance(tau, (numbers.Real, np.ndarray)):
        problems.append(f"tau: got {_describe(tau)} ({type(tau).__name__}); a real "
                        "finite number > 0 is required")
    else:
        tau_a = np.asarray(tau)
        if tau_a.ndim != 0 or not (np.issubdtype(tau_a.dtype, np.integer)
                                   or np.issubdtype(tau_a.dtype, np.floating)):
            problems.append(f"tau: got {_describe(tau)}; a real finite scalar > 0 "
                            "is required")
        else:
            tau_f = float(tau_a)
            if not np.isfinite(tau_f) or tau_f <= 0.0:
                problems.append(f"tau: got {tau_f!r}; a finite delay > 0 is "
                                "required")
                tau_f = None
    p_i = _check_p(p, problems)
    j = _check_shift_index(shift_invariant, m, problems)
    _raise(problems, "delay system")
    if shift_invariant is None:
        return A_arr, B_arr, tau_f, p_i
    return A_arr, B_arr, tau_f, p_i, j


def validate_batch(A, B, tau, p, shift_invariant=None):
    """Validate the data of a stack of DDEs (one per grid point).

    Structural problems (shapes, ``p``, ``shift_invariant``) raise one
    ``ValueError`` listing all of them.  Per-point problems (non-finite
    entries, non-finite or non-positive delay) do **not** raise; they are
    reported in the returned ``valid`` mask.

    Parameters
    ----------
    A : array_like, shape (K, n, n)
    B : array_like, shape (K, n, m) or (n, m)
        A 2-D ``B`` is shared by all points.
    tau : array_like, shape (K,) or scalar
    p : int
        Integer ``>= 1``, common to all points.
    shift_invariant : int or None, optional

    Returns
    -------
    A : ndarray, shape (K, n, n)
    B : ndarray, shape (K, n, m)
    tau : ndarray, shape (K,)
    p : int
    shift_invariant : int or None
    valid : ndarray of bool, shape (K,)
        ``False`` where ``A``, ``B`` or ``tau`` is not finite or ``tau <= 0``.
    """
    problems: list = []
    A_arr = _as_real_array("A", A, problems)
    B_arr = _as_real_array("B", B, problems)
    tau_arr = _as_real_array("tau", tau, problems)
    K = n = m = None
    if A_arr is not None:
        if A_arr.ndim != 3 or A_arr.shape[1] != A_arr.shape[2] or A_arr.shape[1] == 0:
            problems.append(f"A: got shape {A_arr.shape}; a stack of non-empty "
                            "square matrices (K, n, n) is required")
        else:
            K, n = A_arr.shape[0], A_arr.shape[1]
    if B_arr is not None:
        if B_arr.ndim not in (2, 3):
            problems.append(f"B: got shape {B_arr.shape}; (K, n, m) or a shared "
                            "(n, m) is required")
        else:
            m = B_arr.shape[-1]
            if n is not None and B_arr.shape[-2] != n:
                problems.append(f"B: got shape {B_arr.shape}; it must have n = {n} "
                                f"rows like A (shape {A_arr.shape})")
            if B_arr.ndim == 3 and K is not None and B_arr.shape[0] != K:
                problems.append(f"B: got shape {B_arr.shape}; its leading "
                                f"dimension must equal K = {K} (A has shape "
                                f"{A_arr.shape})")
            rows = n if n is not None else B_arr.shape[-2]
            if not 1 <= m <= rows:
                problems.append(f"B: got shape {B_arr.shape}; the number of "
                                f"delayed coordinates m = {m} must satisfy "
                                f"1 <= m <= n = {rows}")
                m = None
    if tau_arr is not None:
        if tau_arr.ndim > 1 or (tau_arr.ndim == 1 and K is not None
                                and tau_arr.shape[0] != K):
            problems.append(f"tau: got shape {tau_arr.shape}; a scalar or shape "
                            f"(K,) = ({K},) is required")
    p_i = _check_p(p, problems)
    j = _check_shift_index(shift_invariant, m, problems)
    _raise(problems, "batch of delay systems")
    B_arr = np.broadcast_to(B_arr, (K,) + B_arr.shape[-2:])
    tau_arr = np.broadcast_to(tau_arr, (K,))
    with np.errstate(invalid="ignore"):
        valid = (np.isfinite(A_arr).all(axis=(1, 2))
                 & np.isfinite(B_arr).all(axis=(1, 2))
                 & np.isfinite(tau_arr) & (tau_arr > 0))
    return A_arr, B_arr, tau_arr, p_i, j, valid


# ---------------------------------------------------------------------------
# step matrices
# ---------------------------------------------------------------------------
#: Padé(13, 13) coefficients and the bound theta_13 (Higham 2005; Al-Mohy & Higham 2009).
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
           1187353796428800.0, 129060195264000.0, 10559470521600.0, 670442572800.0,
           33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA13 = 5.371920351148152
#: |c_27| = (13!)^2 / (26! 27!), leading coefficient of the Padé-13 backward error series.
_C27 = 8.829961602018678e-36


def _norm1(X: np.ndarray) -> np.ndarray:
    return np.abs(X).sum(axis=1).max(axis=1)


def _expm_stack(M: np.ndarray) -> np.ndarray:
    """Stacked matrix exponential, numpy only (scaling and squaring, Padé degree 13).

    The scaling follows Al-Mohy & Higham, SIAM J. Matrix Anal. Appl. 31(3), 970-989
    (2009), Algorithm 3.1 for degree 13 with exact 1-norms instead of estimates:
    ``s = ceil(log2(max(d_8, d_10) / theta_13))``, ``d_k = |M^k|_1^{1/k}`` (which avoids
    the overscaling of ``|M|_1``-based scaling for badly scaled matrices such as the
    drill-string ``A h``), plus the ``ell`` correction from ``| |2^-s M|^27 |_1``.  All
    matrices are handled by stacked numpy calls, and only numpy's BLAS is used:
    interleaving scipy's and numpy's multi-threaded OpenBLAS pools (numpy ``eigvals``
    next to ``scipy.linalg.expm``) made the batch functions up to ~10 x slower on a
    2-core machine.  Non-finite input gives NaN, overflow inf/NaN (no exception).
    """
    K, n, _ = M.shape
    if K == 0:
        return np.zeros_like(M)
    with np.errstate(all="ignore"):
        finite = np.isfinite(M).all(axis=(1, 2))
        A = np.where(finite[:, None, None], M, 0.0)
        A2 = A @ A
        A4 = A2 @ A2
        A6 = A4 @ A2
        eta = np.maximum(_norm1(A4 @ A4) ** 0.125, _norm1(A4 @ A6) ** 0.1)
        eta = np.where(np.isfinite(eta), eta, _norm1(A))
        s = np.clip(np.ceil(np.log2(np.maximum(eta, 1e-300) / _THETA13)), 0, 2000)
        # ell: extra squarings if rounding in the Padé evaluation could dominate
        absA = np.abs(A) * np.ldexp(1.0, -s.astype(np.int64))[:, None, None]
        v = np.ones((K, 1, n))
        log2v = np.zeros(K)                 # e^T |X|^27 in the log domain (no overflow)
        for _ in range(27):
            v = v @ absA
            vmax = v.max(axis=(1, 2))
            vmax = np.where(vmax > 0, vmax, 1.0)
            v /= vmax[:, None, None]
            log2v += np.log2(vmax)
        nA = _norm1(absA)
        log2_alpha = np.log2(_C27) + log2v - np.log2(np.where(nA > 0, nA, 1.0))
        ell = np.ceil((log2_alpha + 53.0) / 26.0)
        ell = np.where(np.isfinite(ell) & (nA > 0), np.maximum(ell, 0.0), 0.0)
        s = np.clip(s + ell, 0, 2000).astype(np.int64)
        c = np.ldexp(1.0, -s)[:, None, None]
        X, X2, X4, X6 = A * c, A2 * c ** 2, A4 * c ** 4, A6 * c ** 6
        big = ~(np.isfinite(X6).all(axis=(1, 2)))            # powers overflowed: recompute
        if big.any():
            X[big] = A[big] * c[big]
            X2[big] = X[big] @ X[big]
            X4[big] = X2[big] @ X2[big]
            X6[big] = X4[big] @ X2[big]
        b = _PADE13
        ident = np.eye(n)
        U = X @ (X6 @ (b[13] * X6 + b[11] * X4 + b[9] * X2)
                 + b[7] * X6 + b[5] * X4 + b[3] * X2 + b[1] * ident)
        V = (X6 @ (b[12] * X6 + b[10] * X4 + b[8] * X2)
             + b[6] * X6 + b[4] * X4 + b[2] * X2 + b[0] * ident)
        E = np.linalg.solve(V - U, V + U)   # |X| small enough: V - U well conditioned
        for j in range(int(s.max())):
            idx = np.flatnonzero(s > j)
            if idx.size == K:
                E = E @ E
            else:
                E[idx] = E[idx] @ E[idx]
    E[~finite] = np.nan
    return E


def _augmented_expm(A: np.ndarray, B: np.ndarray, h: np.ndarray):
    """Stacked ``expm([[A, B], [0, 0]] h)`` -> ``(P, R)``; A (c,n,n), B (c,n,r)."""
    c, n, _ = A.shape
    r = B.shape[2]
    M = np.zeros((c, n + r, n + r))
    hh = h[:, None, None]
    M[:, :n, :n] = A * hh
    M[:, :n, n:] = B * hh
    E = _expm_stack(M)
    return E[:, :n, :n], E[:, :n, n:]


def step_matrices(A, B, h):
    """One-step matrices ``P = expm(A h)`` and ``R = int_0^h expm(A s) ds B``.

    Computed from the augmented exponential ``expm([[A, B], [0, 0]] h)``
    (top-left block ``P``, top-right block ``R``); ``A`` may be singular.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, r)
        Any number of columns ``r >= 0`` (e.g. ``B`` or its factor ``U_s``).
    h : float
        Step, finite and ``> 0``.

    Returns
    -------
    P : ndarray, shape (n, n)
    R : ndarray, shape (n, r)
    """
    problems: list = []
    A_arr = _as_real_array("A", A, problems)
    B_arr = _as_real_array("B", B, problems)
    if A_arr is not None and (A_arr.ndim != 2 or A_arr.shape[0] != A_arr.shape[1]):
        problems.append(f"A: got shape {A_arr.shape}; (n, n) is required")
    if B_arr is not None and (B_arr.ndim != 2 or (
            A_arr is not None and A_arr.ndim == 2 and B_arr.shape[0] != A_arr.shape[0])):
        problems.append(f"B: got shape {B_arr.shape}; (n, r) with n = rows of A "
                        "is required")
    for name, arr in (("A", A_arr), ("B", B_arr)):
        if arr is not None and arr.size and not np.all(np.isfinite(arr)):
            problems.append(f"{name}: contains non-finite entries")
    h_f = None
    try:
        h_f = float(h)
    except (TypeError, ValueError):
        problems.append(f"h: got {_describe(h)}; a finite step > 0 is required")
    if h_f is not None and (not np.isfinite(h_f) or h_f <= 0):
        problems.append(f"h: got {h_f!r}; a finite step > 0 is required")
    _raise(problems, "step-matrix arguments")
    P, R = _augmented_expm(A_arr[None], B_arr[None], np.array([h_f]))
    return P[0], R[0]


def step_matrices_batch(A, B, h):
    """Stacked :func:`step_matrices` (one vectorised matrix exponential, :func:`_expm_stack`).

    Parameters
    ----------
    A : array_like, shape (K, n, n)
    B : array_like, shape (K, n, r)
    h : array_like, shape (K,)

    Returns
    -------
    P : ndarray, shape (K, n, n)
    R : ndarray, shape (K, n, r)
        Non-finite input at a point gives non-finite output at that point
        (no exception).
    """
    A_arr = np.asarray(A, dtype=float)
    B_arr = np.asarray(B, dtype=float)
    h_arr = np.asarray(h, dtype=float)
    if (A_arr.ndim != 3 or A_arr.shape[1] != A_arr.shape[2] or B_arr.ndim != 3
            or B_arr.shape[:2] != A_arr.shape[:2] or h_arr.shape != A_arr.shape[:1]):
        raise ValueError(f"step_matrices_batch: need A (K, n, n), B (K, n, r), "
                         f"h (K,); got A {A_arr.shape}, B {B_arr.shape}, "
                         f"h {h_arr.shape}")
    if A_arr.shape[0] == 0:
        n, r = A_arr.shape[1], B_arr.shape[2]
        return np.zeros((0, n, n)), np.zeros((0, n, r))
    return _augmented_expm(A_arr, B_arr, h_arr)


# ---------------------------------------------------------------------------
# maps
# ---------------------------------------------------------------------------
def compress_delay_input(B, rtol: float = RANK_RTOL):
    """Low-rank factorisation ``B ~= U_s @ V.T`` from a truncated thin SVD.

    Parameters
    ----------
    B : array_like, shape (n, m)
    rtol : float, optional
        Singular values ``<= rtol * max(s)`` are dropped.

    Returns
    -------
    U_s : ndarray, shape (n, k)
        Left singular vectors scaled by the singular values.
    V : ndarray, shape (m, k)
        Right singular vectors (orthonormal columns).  If ``k == m`` the
        exact factorisation ``U_s = B``, ``V = I`` is returned instead.
    """
    B = np.asarray(B, dtype=float)
    U_s, V = _compress_stack(B[None], np.ones(1, dtype=bool), rtol)
    return U_s[0], V[0]


def _compress_stack(B: np.ndarray, valid: np.ndarray, rtol: float = RANK_RTOL):
    """Common-rank factorisation of a stack ``B`` (K, n, m) -> (U_s, V)."""
    K, n, m = B.shape
    if K == 0 or not valid.any():
        return np.zeros((K, n, 0)), np.zeros((K, m, 0))
    Bv = np.where(valid[:, None, None], B, 0.0)
    U, s, Vt = np.linalg.svd(Bv, full_matrices=False)  # s (K, min(n, m)), descending
    smax = s[:, :1]
    rank = np.count_nonzero((s > rtol * smax) & (smax > 0), axis=1)
    k = int(rank[valid].max())
    if k == m:
        return B.copy(), np.broadcast_to(np.eye(m), (K, m, m)).copy()
    if k == 0:
        return np.zeros((K, n, 0)), np.zeros((K, m, 0))
    U_s = U[:, :, :k] * s[:, None, :k]
    V = np.swapaxes(Vt[:, :k, :], 1, 2)
    return U_s, V


def _assemble(P: np.ndarray, Ru: np.ndarray, Vt: np.ndarray, p: int) -> np.ndarray:
    """Stacked map on (z_i, q_{i-1}, ..., q_{i-p}); P (c,n,n), Ru (c,n,k), Vt (c,k,m)."""
    c, n, _ = P.shape
    k, m = Vt.shape[1], Vt.shape[2]
    d = n + p * k
    G = np.zeros((c, d, d))
    G[:, :n, :n] = P
    if k:
        G[:, :n, n + (p - 1) * k:] = Ru
        G[:, n:n + k, :m] = Vt
        if p > 1:
            idx = np.arange((p - 1) * k)
            G[:, n + k + idx, n + idx] = 1.0
    return G


def _check_shift(A: np.ndarray, B: np.ndarray, j: int, mask: np.ndarray) -> None:
    """Raise if ``A[:, :, j] + B[:, :, j]`` is not ~0 at the points in ``mask``."""
    if not mask.any():
        return
    Av, Bv = A[mask], B[mask]
    resid = np.abs(Av[:, :, j] + Bv[:, :, j]).max(axis=1)
    scale = np.maximum(1.0, np.maximum(np.abs(Av).max(axis=(1, 2)),
                                       np.abs(Bv).max(axis=(1, 2))))
    bad = resid > SHIFT_RTOL * scale
    if bad.any():
        pts = np.flatnonzero(mask)[bad]
        worst = float((resid / scale).max())
        where = ("" if A.shape[0] == 1 else
                 f" at {pts.size} point(s), e.g. indices {pts[:5].tolist()}")
        raise ValueError(
            f"shift_invariant: got {j}, but A[:, {j}] + B[:, {j}] is not zero"
            f"{where} (max relative residual {worst:.3e} > {SHIFT_RTOL:g}); "
            f"a constant shift of y_{j} is not a solution, so the multiplier 1 "
            "cannot be deflated; pass shift_invariant=None or a valid index")


def _deflate(G: np.ndarray, Vt: np.ndarray, n: int, p: int, j: int) -> np.ndarray:
    """Quotient map S G T removing the multiplier-1 eigenvector of the shift of y_j."""
    c, d, _ = G.shape
    e = np.zeros((c, d))
    e[:, j] = 1.0
    if Vt.shape[1]:
        e[:, n:] = np.tile(Vt[:, :, j], (1, p))
    Gm = G - e[:, :, None] * G[:, j:j + 1, :]
    keep = np.delete(np.arange(d), j)
    return Gm[:, keep[:, None], keep[None, :]]


def _maps(A, B, h, p, j, valid, factors=None):
    """Build stacked compressed (and optionally deflated) maps.

    ``factors = (U_s, V)`` of :func:`_compress_stack` may be passed (e.g. computed once
    for a whole batch).  Returns ``(G, ok)`` where ``ok`` marks points whose map is finite.
    """
    c, n, _ = A.shape
    U_s, V = _compress_stack(B, valid) if factors is None else factors
    Vt = np.swapaxes(V, 1, 2)
    A0 = np.where(valid[:, None, None], A, 0.0)
    U0 = np.where(valid[:, None, None], U_s, 0.0)
    h0 = np.where(valid, h, 1.0)
    P, Ru = _augmented_expm(A0, U0, h0)
    G = _assemble(P, Ru, Vt, p)
    if j is not None:
        G = _deflate(G, Vt, n, p, j)
    ok = valid & np.isfinite(G).all(axis=(1, 2))
    G[~ok] = 0.0
    return G, ok


def _eigvals_stack(G: np.ndarray, ok: np.ndarray):
    """Stacked eigenvalues; a failing point gets NaN and ``ok`` False."""
    try:
        mu = np.linalg.eigvals(G).astype(complex, copy=False)
    except np.linalg.LinAlgError:
        mu = np.full(G.shape[:2], np.nan + 0j)
        for i in np.flatnonzero(ok):
            try:
                mu[i] = np.linalg.eigvals(G[i])
            except np.linalg.LinAlgError:
                ok[i] = False
    mu[~ok] = np.nan
    return mu, ok


def semidiscretization_matrix(A, B, tau, p):
    """Dense reference map ``G`` of the zeroth-order semi-discretization.

    The state is ``w_i = (z_i, y_{i-1}, ..., y_{i-p})`` and
    ``w_{i+1} = G w_i`` with the block structure given in the module
    docstring (Insperger & Stepan 2002, Eqs. (47)-(48), (77)-(79)).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    tau : float
        Delay ``> 0``.
    p : int
        Integer ``>= 1``; step ``h = tau / (p + 1/2)``.

    Returns
    -------
    G : ndarray, shape (n + p*m, n + p*m)
    """
    A, B, tau, p = validate_system(A, B, tau, p)
    n, m = B.shape
    h = tau / (p + 0.5)
    P, R = step_matrices(A, B, h)
    G = _assemble(P[None], R[None], np.eye(m)[None], p)[0]
    return G


def _single(A, B, tau, p, shift_invariant):
    if shift_invariant is None:
        A, B, tau, p = validate_system(A, B, tau, p)
        j = None
    else:
        A, B, tau, p, j = validate_system(A, B, tau, p, shift_invariant)
        _check_shift(A[None], B[None], j, np.ones(1, dtype=bool))
    h = tau / (p + 0.5)
    G, ok = _maps(A[None], B[None], np.array([h]), p, j, np.ones(1, dtype=bool))
    if not ok[0]:
        raise ValueError(f"the step matrices expm(A h), h = {h:g}, are not finite "
                         "(overflow); the system grows too fast for this step - "
                         "increase p")
    return G[0], h


def compressed_map(A, B, tau, p, shift_invariant: Optional[int] = None):
    """Compressed (and optionally deflated) semi-discretization map.

    Parameters
    ----------
    A, B, tau, p
        As in :func:`semidiscretization_matrix`.
    shift_invariant : int or None, optional
        Index ``j`` (``0 <= j < m``) with ``A[:, j] + B[:, j] == 0``; the
        exact multiplier 1 of the constant shift of ``y_j`` is removed.

    Returns
    -------
    G_c : ndarray, shape (d, d)
        ``d = n + p*k`` (``k = rank(B)``), minus one if deflated.  The state is
        ``(z_i, q_{i-1}, ..., q_{i-p})``, ``q = V^T y``.
    """
    return _single(A, B, tau, p, shift_invariant)[0]


def multipliers(A, B, tau, p, k: Optional[int] = None,
                shift_invariant: Optional[int] = None) -> np.ndarray:
    """Characteristic multipliers of the (compressed) semi-discretization map.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    tau : float
    p : int
    k : int or None, optional
        Return only the ``k`` largest in modulus.
    shift_invariant : int or None, optional
        See :func:`compressed_map`.

    Returns
    -------
    mu : ndarray of complex, shape (d,) or (min(k, d),)
        Eigenvalues sorted by decreasing modulus.  They are the nonzero
        multipliers of the dense map ``G`` plus fewer zeros (``d = n + p*rank(B)``,
        minus one if deflated).
    """
    G, _ = _single(A, B, tau, p, shift_invariant)
    mu = np.linalg.eigvals(G).astype(complex, copy=False)
    mu = mu[np.argsort(-np.abs(mu), kind="stable")]
    if k is not None:
        if isinstance(k, (bool, np.bool_)) or not isinstance(k, numbers.Integral) or k < 0:
            raise ValueError(f"k: got {_describe(k)}; None or an integer >= 0 is "
                             "required")
        mu = mu[:int(k)]
    return mu


def spectral_radius(A, B, tau, p, shift_invariant: Optional[int] = None) -> float:
    """Largest modulus of the characteristic multipliers.

    Uses the compressed map (dimension ``n + p*rank(B)``); identical, up to
    round-off, to ``max|eig(semidiscretization_matrix(A, B, tau, p))|`` (the
    compression only removes zero multipliers).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    tau : float
    p : int
    shift_invariant : int or None, optional
        See :func:`compressed_map`.

    Returns
    -------
    rho : float
        ``< 1``: asymptotically stable (within the discretization error).
    """
    G, _ = _single(A, B, tau, p, shift_invariant)
    return float(np.abs(np.linalg.eigvals(G)).max())


def _dominant(mu: np.ndarray):
    """Dominant multiplier per row of ``mu`` (c, d), with Im >= 0."""
    c = mu.shape[0]
    if mu.shape[1] == 0:
        return np.full(c, np.nan + 0j)
    a = np.abs(mu)
    nan_rows = np.isnan(a).any(axis=1)
    a = np.where(np.isnan(a), -1.0, a)
    dom = mu[np.arange(c), np.argmax(a, axis=1)]
    # real maps: eigenvalues come in conjugate pairs -> pick Im >= 0
    dom = dom.real + 1j * np.abs(dom.imag)
    dom[nan_rows] = np.nan
    return dom


def _log_over_h(mu: np.ndarray, h: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.log(mu.astype(complex)) / h


def dominant_root(A, B, tau, p, shift_invariant: Optional[int] = None):
    """Estimate of the rightmost characteristic exponent.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    tau : float
    p : int
    shift_invariant : int or None, optional
        See :func:`compressed_map`.

    Returns
    -------
    lam : complex
        ``log(mu) / h`` with ``h = tau / (p + 1/2)`` (principal logarithm, so
        ``|Im lam| <= pi / h``); ``Re lam`` is the growth (> 0) or decay (< 0)
        rate in 1/time.  Of a conjugate pair the one with ``Im >= 0`` is
        returned.  ``-inf`` if the dominant multiplier is 0.
    mu : complex
        The dominant multiplier.
    """
    G, h = _single(A, B, tau, p, shift_invariant)
    mu = _dominant(np.linalg.eigvals(G).astype(complex)[None])[0]
    return complex(_log_over_h(np.array([mu]), np.array([h]))[0]), complex(mu)


# ---------------------------------------------------------------------------
# batches
# ---------------------------------------------------------------------------
def _batch_dominant(A, B, tau, p, shift_invariant, chunk_size, need_mu):
    A, B, tau, p, j, valid = validate_batch(A, B, tau, p, shift_invariant)
    K, n, _ = A.shape
    if j is not None:
        _check_shift(A, B, j, valid)
    if isinstance(chunk_size, (bool, np.bool_)) or not isinstance(
            chunk_size, numbers.Integral) or chunk_size < 1:
        raise ValueError(f"chunk_size: got {_describe(chunk_size)}; an integer "
                         ">= 1 is required")
    h = np.where(valid, tau, np.nan) / (p + 0.5)
    rho = np.full(K, np.nan)
    mu_dom = np.full(K, np.nan + 0j)
    ok_all = np.zeros(K, dtype=bool)
    if K == 0 or not valid.any():
        return rho, mu_dom, h, ~ok_all
    # common rank over the batch -> common map dimension
    U_s, V = _compress_stack(B, valid)
    d = n + p * U_s.shape[2]
    step = int(max(1, min(chunk_size, _CHUNK_BYTES // (8 * d * d))))
    for s in range(0, K, step):
        sl = slice(s, min(K, s + step))
        v = valid[sl]
        if not v.any():
            continue
        G, ok = _maps(A[sl], B[sl], h[sl], p, j, v.copy(), (U_s[sl], V[sl]))
        mu, ok = _eigvals_stack(G, ok)
        with np.errstate(invalid="ignore"):
            rho[sl] = np.where(ok, np.abs(mu).max(axis=1) if mu.shape[1] else np.nan,
                               np.nan)
        if need_mu:
            mu_dom[sl] = np.where(ok, _dominant(mu), np.nan)
        ok_all[sl] = ok
    return rho, mu_dom, h, ~ok_all


def spectral_radius_batch(A, B, tau, p, shift_invariant: Optional[int] = None, *,
                          chunk_size: int = DEFAULT_CHUNK,
                          return_invalid: bool = False):
    """Spectral radius for many systems (grid points) at once.

    The maps of a chunk of points are stacked into a ``(c, d, d)`` array and
    handed to one ``np.linalg.eigvals`` call (no Python loop per point); the
    matrix exponentials use one stacked call (:func:`_expm_stack`).  The rank
    used for the compression is the largest rank of ``B`` over the batch, so
    all maps have the same dimension.

    Parameters
    ----------
    A : array_like, shape (K, n, n)
    B : array_like, shape (K, n, m) or (n, m)
    tau : array_like, shape (K,) or scalar
    p : int
        Common integer ``>= 1``; ``h_i = tau_i / (p + 1/2)``.
    shift_invariant : int or None, optional
        Index ``j`` with ``A[:, j] + B[:, j] == 0`` at every valid point;
        raises ``ValueError`` (naming the offending point indices) otherwise,
        because that is a modelling error rather than a bad point.
    chunk_size : int, optional
        Maximum number of points per stacked eigenvalue call (further reduced
        so that one stacked map array stays below ~64 MiB).
    return_invalid : bool, optional
        Also return the mask of invalid points.

    Returns
    -------
    rho : ndarray, shape (K,)
        NaN at invalid points: non-finite ``A``/``B``/``tau``, ``tau <= 0``,
        overflow in ``expm`` or eigenvalue failure.  Never raises for a single
        bad point.
    invalid : ndarray of bool, shape (K,)
        Only if ``return_invalid``; ``True`` exactly where ``rho`` is NaN.
    """
    rho, _, _, invalid = _batch_dominant(A, B, tau, p, shift_invariant,
                                         chunk_size, need_mu=False)
    return (rho, invalid) if return_invalid else rho


def dominant_root_batch(A, B, tau, p, shift_invariant: Optional[int] = None, *,
                        chunk_size: int = DEFAULT_CHUNK,
                        return_invalid: bool = False):
    """Batched :func:`dominant_root`.

    Parameters
    ----------
    A, B, tau, p, shift_invariant, chunk_size, return_invalid
        As in :func:`spectral_radius_batch`.

    Returns
    -------
    lam : ndarray of complex, shape (K,)
        ``log(mu) / h_i``; NaN at invalid points.
    mu : ndarray of complex, shape (K,)
        Dominant multipliers (``Im >= 0`` of a conjugate pair); NaN at invalid
        points.
    invalid : ndarray of bool, shape (K,)
        Only if ``return_invalid``.
    """
    _, mu, h, invalid = _batch_dominant(A, B, tau, p, shift_invariant,
                                        chunk_size, need_mu=True)
    lam = _log_over_h(mu, h)
    lam[invalid] = np.nan
    return (lam, mu, invalid) if return_invalid else (lam, mu)
