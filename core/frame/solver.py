"""Sparse SPD solver for the voxel Laplace problem of the field stage.

Conjugate gradients (own implementation: the stopping test is the true relative residual
``||b - A x|| / ||b||``, recomputed before returning) preconditioned by one aggregation
multigrid cycle whose aggregates are geometric: the 2x2x2 voxel blocks of ``grid_index``
(vectorised, no graph search).  Design, as measured in bench/bench_solver.py (bench/README.md):

- unsmoothed aggregation (piecewise-constant prolongator scaled by the near-null-space vector
  D^-1/2 1, Galerkin coarse operators P^T A P, which stay 7-point): a very cheap setup;
- its weak coarse correction made up by an over-correction factor 1.5 and a W-cycle
  (2 coarse cycles per level), damped Jacobi smoothing (omega = 2 / (1.15 rho(D^-1 A)), rho
  by Gershgorin on the finest level and a few Lanczos steps below), one sweep before and one
  after, so the preconditioner is symmetric positive definite;
- a sparse direct factorisation (``splu``) of the coarsest level (<= ``coarse_size``).

(Row blocks of the matrix-vector products on threads -- csr_matvec releases the GIL -- were
tried: the build's peak memory rose by ~40 B per unknown (per-thread allocator arenas), more
than the 300 B budget allows; not kept.)

Iterations stay at 14-16 for 1e-10 from 0.1 M to 6 M unknowns; smoothed aggregation takes
fewer iterations but its denser coarse operators cost more than they save.  Jacobi scaling is
built into the smoother, so diagonals up to ~1e6 (crossing fractions ~1e-6) do no harm.

numpy + scipy only.  The setup (the hierarchy) is done once per matrix in
:class:`LaplaceSolver` and reused for every right-hand side.
"""

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..constants import MULTIGRID_MAX_LEVELS as _MAX_LEVELS, SOLVER_RTOL
from ..errors import ComputationError, InputError

__all__ = ["LaplaceSolver", "MultigridOptions", "SolveInfo", "solve_laplace", "conjugate_gradient"]


@dataclass
class SolveInfo:
    """What a solve did.

    Attributes
    ----------
    iterations : int
        CG iterations (one preconditioner application each).
    relative_residual : float
        ``||b - A x|| / ||b||`` of the returned x, recomputed from A (0 if b = 0).
    setup_seconds : float
        Time spent building the multigrid hierarchy (once per LaplaceSolver).
    solve_seconds : float
        Time of this solve.
    levels : list of int
        Unknowns per multigrid level, finest first.
    converged : bool
        ``relative_residual <= rtol`` (always True for a returned result: a solve that does not
        converge raises :class:`~core.errors.ComputationError`).
    """

    iterations: int
    relative_residual: float
    setup_seconds: float
    solve_seconds: float
    levels: list = field(default_factory=list)
    converged: bool = True


# ----------------------------------------------------------------------------------------------
# reductions
# ----------------------------------------------------------------------------------------------

def _dot(x, y):
    """x . y without BLAS: a multithreaded BLAS dot stalls for milliseconds when the cores are
    shared (measured 7 ms vs 0.5 ms for 1 M entries on a busy 2-core machine)."""
    return float(np.einsum("i,i->", x, y))


def _norm(x):
    return float(np.sqrt(np.einsum("i,i->", x, x)))


# ----------------------------------------------------------------------------------------------
# conjugate gradients
# ----------------------------------------------------------------------------------------------

def conjugate_gradient(A, b, precondition=None, x0=None, rtol=SOLVER_RTOL, maxiter=500,
                       progress=None):
    """Preconditioned CG until the true relative residual ``||b - A x|| / ||b|| <= rtol``.

    Parameters
    ----------
    A : (n, n) scipy.sparse matrix, SPD
    b : (n,) float64
    precondition : callable (n,) -> (n,), SPD linear operator, or None (identity)
    x0 : (n,) float64 or None
        Initial guess (zero if None).
    rtol : float
        Relative residual to reach.
    maxiter : int
        Iterations allowed before :class:`ComputationError`.
    progress : callable(fraction, message) or None
        Called once per iteration; an exception it raises propagates unchanged.

    Returns
    -------
    x : (n,) float64
    iterations : int
    relative_residual : float
        Recomputed as ``||b - A x|| / ||b||``.

    Raises
    ------
    ComputationError
        Not converged within maxiter (the message gives the residual reached), or a breakdown
        (matrix or preconditioner not positive definite, non-finite values).
    """
    bnorm = _norm(b)
    n = b.shape[0]
    if bnorm == 0.0:
        return np.zeros(n), 0, 0.0
    if x0 is None:
        x = np.zeros(n)
        r = b.copy()
    else:
        x = np.array(x0, dtype=np.float64, copy=True)
        r = b - A @ x
    res = _norm(r) / bnorm
    if res <= rtol:
        return x, 0, res
    res0 = max(res, 1.0)
    log_start = np.log(res)
    log_span = log_start - np.log(rtol)
    z = precondition(r) if precondition is not None else r.copy()
    p = z.copy()
    rz = _dot(r, z)
    it = 0
    while True:
        if it >= maxiter:
            raise ComputationError(
                f"the Laplace solve did not converge: relative residual {res:.3e} after {it} "
                f"iterations, {rtol:.1e} required; raise maxiter or check that the matrix is "
                f"symmetric positive definite")
        it += 1
        q = A @ p
        pq = _dot(p, q)
        if not (pq > 0.0 and np.isfinite(pq) and rz > 0.0):
            raise ComputationError(
                f"conjugate gradients broke down at iteration {it} (p.Ap = {pq:.3e}, "
                f"r.z = {rz:.3e}): the matrix or the preconditioner is not positive definite")
        alpha = rz / pq
        x += alpha * p
        r -= alpha * q
        res = _norm(r) / bnorm
        if res <= rtol:
            # the recursive residual drifts from the true one: check, replace and go on if needed
            r = b - A @ x
            res = _norm(r) / bnorm
            if res <= rtol:
                break
        if not np.isfinite(res):
            raise ComputationError(f"conjugate gradients produced non-finite values at "
                                   f"iteration {it}; check A and b for inf/NaN")
        if res > 1e6 * res0:
            raise ComputationError(
                f"conjugate gradients diverged (relative residual {res:.1e} at iteration {it}): "
                f"the matrix is singular or not positive definite, e.g. a part of the domain "
                f"that touches no Dirichlet boundary; remove such parts")
        if progress is not None:
            frac = (log_start - np.log(max(res, 1e-300))) / log_span
            progress(float(min(max(frac, 0.0), 1.0)),
                     f"CG iteration {it}: relative residual {res:.2e}")
        z = precondition(r) if precondition is not None else r.copy()
        rz_new = _dot(r, z)
        p *= rz_new / rz
        p += z
        rz = rz_new
    if progress is not None:
        progress(1.0, f"converged in {it} iterations: relative residual {res:.2e}")
    return x, it, res


# ----------------------------------------------------------------------------------------------
# multigrid hierarchy
# ----------------------------------------------------------------------------------------------

def _blocks(grid_index, shift):
    """Block ids of the (2^shift)^3 voxel blocks: (n,) int64 ids, (nc, 3) int64 block index."""
    blk = grid_index >> shift
    lo = blk.min(axis=0)
    blk = blk - lo
    ext = blk.max(axis=0) + 1
    key = (blk[:, 0] * ext[1] + blk[:, 1]) * ext[2] + blk[:, 2]
    total = int(ext[0]) * int(ext[1]) * int(ext[2])
    if total <= 8 * key.size + 1024:
        used = np.zeros(total, bool)
        used[key] = True
        keys = np.flatnonzero(used)
        del used
        agg = np.searchsorted(keys, key)           # (no cumulative count over the whole box)
    else:
        keys, agg = np.unique(key, return_inverse=True)
        agg = agg.ravel().astype(np.int64)
    kz = keys % ext[2]
    rest = keys // ext[2]
    coarse_index = np.stack([rest // ext[1], rest % ext[1], kz], axis=1) + lo
    return agg, coarse_index.astype(np.int64)


def _aggregate(grid_index):
    """Aggregates = 2x2x2 blocks of voxels; larger blocks if that does not halve the count
    (a grid_index on a coarser lattice).  Returns (n,) ids and the (nc, 3) block index."""
    n = grid_index.shape[0]
    for shift in range(1, 11):
        agg, coarse_index = _blocks(grid_index, shift)
        if 2 * coarse_index.shape[0] <= n:
            break
    return agg, coarse_index


def _row_ids(M):
    """Row index of every stored entry of csr M, (nnz,) int32/int64."""
    return np.repeat(np.arange(M.shape[0], dtype=M.indices.dtype), np.diff(M.indptr))


def _gershgorin(A, dinv):
    """Upper bound of the largest eigenvalue of D^-1 A (max absolute row sum of D^-1 A)."""
    n, ptr, rowsum = A.shape[0], A.indptr, np.zeros(A.shape[0])
    for s in range(0, n, 1 << 20):                 # in chunks: no full copy of |A|
        e = min(s + (1 << 20), n)
        seg = np.abs(A.data[ptr[s]:ptr[e]])
        nonempty = ptr[s:e] < ptr[s + 1:e + 1]
        rowsum[s:e][nonempty] = np.add.reduceat(seg, (ptr[s:e] - ptr[s])[nonempty]) if len(seg) else 0.0
    return float(np.max(rowsum * dinv))


def _spectral_radius(A, dinv, iters=10, seed=0):
    """Estimate (5 % above) of the largest eigenvalue of D^-1 A, A SPD (Lanczos in the D-inner
    product, a few steps)."""
    n = A.shape[0]
    if n <= 64:
        s = np.sqrt(dinv)
        return float(np.linalg.eigvalsh(s[:, None] * A.toarray() * s[None, :]).max())
    s = np.sqrt(dinv)
    rng = np.random.default_rng(seed)
    v = rng.random(n) - 0.5
    v /= _norm(v)
    v_old = np.zeros(n)
    beta = 0.0
    alphas, betas = [], []
    for _ in range(iters):
        w = s * (A @ (s * v))
        alpha = _dot(w, v)
        w -= alpha * v + beta * v_old
        alphas.append(alpha)
        beta = _norm(w)
        if beta < 1e-12:
            break
        betas.append(beta)
        v_old, v = v, w / beta
    k = len(alphas)
    T = np.diag(alphas) + np.diag(betas[:k - 1], 1) + np.diag(betas[:k - 1], -1)
    return 1.05 * float(np.linalg.eigvalsh(T).max())


class _Level:
    """One multigrid level: operator, smoother data, transfer to the next coarser level."""
    __slots__ = ("A", "dinv", "wdinv", "P", "R", "lmax", "lmin")


@dataclass(frozen=True)
class MultigridOptions:
    """Knobs of the multigrid hierarchy; the defaults are the measured best (bench/README.md),
    the other values are the variants bench/bench_solver.py compares.

    sa_levels : levels (from the finest) whose prolongator is smoothed (SA); 0 = unsmoothed
    overcorrect : unsmoothed levels: coarse correction scaled by this (< 2 keeps it SPD), ~1.5
    gamma : coarse cycles per level (2 = W-cycle) on the levels >= gamma_from
    cheb_degree : Chebyshev smoother degree (1 = damped Jacobi, omega = 2 / (rho (1 + lower)))
    cheb_lower : lower end of the smoothed spectrum of D^-1 A, as a fraction of rho
    dtype : floating type of the cycle (the CG itself is always float64)
    """
    sa_levels: int = 0
    overcorrect: float = 1.5
    gamma: int = 2
    gamma_from: int = 0
    cheb_degree: int = 1
    cheb_lower: float = 0.15
    dtype: type = np.float64

    def __post_init__(self):
        if not (0 < self.overcorrect < 2):
            raise InputError(f"overcorrect must lie in (0, 2) (SPD preconditioner), got {self.overcorrect}")
        for name in ("sa_levels", "gamma_from"):
            if int(getattr(self, name)) < 0:
                raise InputError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("gamma", "cheb_degree"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not (0 < self.cheb_lower < 1):
            raise InputError(f"cheb_lower must lie in (0, 1), got {self.cheb_lower}")


def _build_hierarchy(A, grid_index, coarse_size, opts):
    """Aggregation levels of SPD csr A (:class:`MultigridOptions` ``opts``); returns (levels,
    coarsest A, its LU)."""
    dtype = opts.dtype
    levels = []
    gi = grid_index
    d = A.diagonal()
    B = 1.0 / np.sqrt(d)        # near-null-space candidate (the constant, Jacobi-scaled)
    for depth in range(_MAX_LEVELS - 1):
        n = A.shape[0]
        if n <= coarse_size:
            break
        agg, coarse_gi = _aggregate(gi)
        nc = coarse_gi.shape[0]
        if nc >= n:
            break
        lev = _Level()
        dinv = 1.0 / d
        rho = _gershgorin(A, dinv) if depth == 0 else _spectral_radius(A, dinv)
        lev.lmax = rho
        lev.lmin = rho * opts.cheb_lower
        # tentative prolongator: the candidate B restricted to each aggregate, normalised
        norms = np.sqrt(np.bincount(agg, weights=B * B, minlength=nc))
        P = sp.csr_matrix((B / norms[agg], agg.astype(np.int32), np.arange(n + 1, dtype=np.int32)),
                          shape=(n, nc))
        if depth < opts.sa_levels:
            # smoothed aggregation: P = (I - 4/3 rho^-1 D^-1 A) P0
            AP0 = A @ P
            AP0.data *= (4.0 / (3.0 * rho)) * dinv[_row_ids(AP0)]
            P = (P - AP0).tocsr()
        R = P.T.tocsr()
        Ac = (R @ (A @ P)).tocsr()
        Ac.sum_duplicates()
        lev.A = A.astype(dtype, copy=False)
        lev.dinv = dinv.astype(dtype, copy=False)
        lev.wdinv = (dinv * (2.0 / (lev.lmax + lev.lmin))).astype(dtype, copy=False)
        lev.R = R.astype(dtype, copy=False)
        if depth >= opts.sa_levels:
            P.data *= opts.overcorrect   # unsmoothed levels only; R keeps the unscaled P^T
        lev.P = P.astype(dtype, copy=False)
        levels.append(lev)
        A = Ac
        d = A.diagonal()
        if not np.all(d > 0):
            raise ComputationError("a coarse multigrid level lost positive definiteness; the "
                                   "matrix is probably not symmetric positive definite")
        B = norms
        gi = coarse_gi
    try:
        lu = spla.splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options=dict(SymmetricMode=True))
    except RuntimeError as exc:
        raise ComputationError(f"the coarsest multigrid level ({A.shape[0]} unknowns) could not "
                               f"be factorised ({exc}): the matrix is singular, probably a part "
                               f"of the domain touches no Dirichlet boundary; remove it") from None
    return levels, A, lu


def _smooth(lev, b, x, degree, need_residual):
    """Chebyshev smoothing of ``lev.A x = b`` for D^-1 A on [lmin, lmax] (x None: zero start).

    Returns (x, r) with r = b - A x if need_residual else None.  Degree 1 is damped Jacobi.
    """
    A = lev.A
    if degree == 1:
        if x is None:
            x = lev.wdinv * b
        else:
            t = A @ x
            np.subtract(b, t, out=t)
            t *= lev.wdinv
            x += t
        if need_residual:
            r = A @ x
            np.subtract(b, r, out=r)
            return x, r
        return x, None
    theta = 0.5 * (lev.lmax + lev.lmin)
    delta = 0.5 * (lev.lmax - lev.lmin)
    sigma = theta / delta
    rho = 1.0 / sigma
    if x is None:
        r = b.copy()
        d = lev.wdinv * b
        x = d.copy()
    else:
        r = A @ x
        np.subtract(b, r, out=r)
        d = lev.wdinv * r
        x += d
    for _ in range(1, degree):
        r -= A @ d
        rho_new = 1.0 / (2.0 * sigma - rho)
        d *= rho_new * rho
        d += (2.0 * rho_new / delta) * lev.dinv * r
        rho = rho_new
        x += d
    if need_residual:
        r -= A @ d
        return x, r
    return x, None


# ----------------------------------------------------------------------------------------------
# public API
# ----------------------------------------------------------------------------------------------

class LaplaceSolver:
    """Multigrid-preconditioned CG for the voxel Laplace system; setup once, solve many times.

    Parameters
    ----------
    A : (n, n) scipy.sparse matrix (csr preferred), float64, symmetric positive definite
        The 7-point Laplacian with sub-voxel Dirichlet rows (any positive scaling).
        Not modified.
    grid_index : (n, 3) int array
        Voxel index (i, j, k) of each unknown; its 2x2x2 blocks become the multigrid aggregates.
    rtol : float
        Relative residual ``||b - A x|| / ||b||`` every solve must reach.
    maxiter : int
        CG iterations allowed before :class:`~core.errors.ComputationError`.
    coarse_size : int
        Coarsening stops at this many unknowns; that level is factorised directly.
    options : :class:`MultigridOptions` or None (the defaults)

    Raises
    ------
    InputError
        A not square / sparse / finite, non-positive diagonal, not symmetric, grid_index shape.
    """

    def __init__(self, A, grid_index, rtol=SOLVER_RTOL, maxiter=500, coarse_size=5000, options=None):
        t0 = time.perf_counter()
        if not sp.issparse(A):
            raise InputError("A must be a scipy.sparse matrix (csr); build it with "
                             "scipy.sparse.csr_matrix")
        if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
            raise InputError(f"A must be a non-empty square matrix, got shape {A.shape}; "
                             f"pass one row and column per unknown")
        n = A.shape[0]
        gi = np.asarray(grid_index)
        if gi.shape != (n, 3) or not np.issubdtype(gi.dtype, np.integer):
            raise InputError(f"grid_index must be an (n, 3) = ({n}, 3) integer array of voxel "
                             f"indices, got shape {gi.shape} dtype {gi.dtype}")
        if not (np.isfinite(rtol) and 0 < rtol < 1):
            raise InputError(f"rtol must lie in (0, 1), got {rtol}")
        if int(maxiter) < 1 or int(coarse_size) < 1:
            raise InputError(f"maxiter and coarse_size must be positive integers, got "
                             f"{maxiter} and {coarse_size}")
        options = MultigridOptions() if options is None else options
        if not isinstance(options, MultigridOptions):
            raise InputError(f"options must be a MultigridOptions, got {type(options).__name__}")
        self.options = options
        A = sp.csr_matrix(A, dtype=np.float64)
        if not A.has_sorted_indices:
            A = A.sorted_indices()
        if not np.all(np.isfinite(A.data)):
            raise InputError("A contains inf or NaN entries; check the crossing fractions "
                             "(a fraction of 0 gives an infinite diagonal: clip it)")
        d = A.diagonal()
        if not np.all(d > 0):
            bad = int(np.count_nonzero(~(d > 0)))
            raise InputError(f"A has {bad} non-positive diagonal entries: it is not positive "
                             f"definite; every unknown needs at least one link or boundary")
        self._check_symmetric(A)
        self.A = A
        self.n = n
        self.rtol = float(rtol)
        self.maxiter = int(maxiter)
        self._levels, self._Ac, self._lu = _build_hierarchy(A, np.asarray(gi, np.int64),
                                                            int(coarse_size), options)
        self.setup_seconds = time.perf_counter() - t0

    @staticmethod
    def _check_symmetric(A):
        """Probabilistic symmetry test: u.(A v) == v.(A u) for random u, v."""
        rng = np.random.default_rng(12345)
        u = rng.random(A.shape[0]) - 0.5
        v = rng.random(A.shape[0]) - 0.5
        Au, Av = A @ u, A @ v
        lhs, rhs = _dot(u, Av), _dot(v, Au)
        scale = _norm(u) * _norm(Av) + _norm(v) * _norm(Au)
        if abs(lhs - rhs) > 1e-10 * scale:
            raise InputError("A is not symmetric; assemble the Dirichlet boundary terms on the "
                             "diagonal and right-hand side only (Gibou), links both ways")

    @property
    def levels(self):
        """Unknowns per level, finest first."""
        return [lev.A.shape[0] for lev in self._levels] + [self._Ac.shape[0]]

    @property
    def memory_bytes(self):
        """Bytes held by the hierarchy (level matrices, prolongators, coarse factors)."""
        def nbytes(M):
            return M.data.nbytes + M.indices.nbytes + M.indptr.nbytes
        total = 0
        for lev in self._levels:
            total += nbytes(lev.P) + nbytes(lev.R) + lev.dinv.nbytes + lev.wdinv.nbytes
            if lev.A is not self.A:
                total += nbytes(lev.A)
        total += nbytes(self._Ac) if self._Ac is not self.A else 0
        total += (self._lu.L.nnz + self._lu.U.nnz) * 12
        return total

    def _cycle(self, l, b):
        """Multigrid cycle on level l for right-hand side b (zero initial guess)."""
        levels = self._levels
        if l == len(levels):
            return self._lu.solve(b.astype(np.float64)).astype(b.dtype, copy=False)
        lev = levels[l]
        deg = self.options.cheb_degree
        x, r = _smooth(lev, b, None, deg, True)
        rc = lev.R @ r
        ec = self._cycle(l + 1, rc)
        if l >= self.options.gamma_from and l + 1 < len(levels):
            nxt = levels[l + 1]
            for _ in range(self.options.gamma - 1):
                t = nxt.A @ ec
                np.subtract(rc, t, out=t)
                ec += self._cycle(l + 1, t)
        x += lev.P @ ec
        x, _ = _smooth(lev, b, x, deg, False)
        return x

    def precondition(self, r):
        """Apply the SPD multigrid preconditioner (one cycle) to a residual, (n,) -> (n,)."""
        if not self._levels:
            return self._lu.solve(r)
        dtype = self._levels[0].A.dtype
        z = self._cycle(0, r.astype(dtype, copy=False))
        return z.astype(np.float64, copy=False)

    def solve(self, b, x0=None, progress=None):
        """Solve ``A x = b`` to the relative residual ``rtol``.

        Parameters
        ----------
        b : (n,) float array
        x0 : (n,) float array or None
            Initial guess.
        progress : callable(fraction, message) or None
            Called once per iteration; an exception it raises propagates unchanged.

        Returns
        -------
        x : (n,) float64
        info : SolveInfo

        Raises
        ------
        InputError
            b or x0 of the wrong shape or not finite.
        ComputationError
            Not converged within maxiter; the message gives the residual reached.
        """
        t0 = time.perf_counter()
        b = self._vector(b, "b")
        if x0 is not None:
            x0 = self._vector(x0, "x0")
        x, it, res = conjugate_gradient(self.A, b, self.precondition, x0=x0, rtol=self.rtol,
                                        maxiter=self.maxiter, progress=progress)
        info = SolveInfo(iterations=it, relative_residual=res,
                         setup_seconds=self.setup_seconds,
                         solve_seconds=time.perf_counter() - t0,
                         levels=self.levels, converged=res <= self.rtol)
        return x, info

    def _vector(self, v, name):
        v = np.asarray(v, dtype=np.float64)
        if v.shape != (self.n,):
            raise InputError(f"{name} must have shape ({self.n},), one value per unknown, got "
                             f"{v.shape}")
        if not np.all(np.isfinite(v)):
            raise InputError(f"{name} contains inf or NaN; check the boundary values")
        return v


def solve_laplace(A, b, grid_index, x0=None, rtol=SOLVER_RTOL, progress=None):
    """One-shot solve of ``A x = b`` (see :class:`LaplaceSolver`); returns (x, SolveInfo)."""
    return LaplaceSolver(A, grid_index, rtol=rtol).solve(b, x0=x0, progress=progress)
