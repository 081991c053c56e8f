"""Source of the RK4 kernel; :mod:`mobman.kernel` binds it to a model.

This file is not imported for its functions: :func:`mobman.kernel.rk4_for`
copies its text into a small module per platform, next to an import of the
platform's ``fields`` function, so that numba compiles one kernel per model
and caches it on disk. (numba keys its cache on the source file, so each
model needs a file of its own.) The name ``fields`` is that global; the
header also fixes the model's sizes ``N_`` (posture) and ``M_`` (controls),
and ``NB_``: either 0, and the number of basis functions ``nb =
lam.shape[1]`` is a run-time size (one compiled kernel serves every number
of harmonics), or the fixed number of basis functions of a kernel
specialised to it (see :data:`mobman.kernel.SPECIALISE_NB`).

The state kernels (``rk4_states``, ``rk4_sensitivities``) are compiled
eagerly for one signature, :data:`STATE_SIG` (read-only arrays accept
writable ones, and ``'A'`` layouts accept any strides of ``c``, ``q0``,
``lam`` and the weights ``W``; the basis samples ``phi`` and the tape are
C-contiguous), so that loading or compiling happens when the kernel module
is imported, where :mod:`mobman.kernel` can catch a broken cache, and a
read-only ``q0`` needs no second compilation. The adjoint sweep's
(``rk4_tape``, ``rk4_costates`` for :data:`COSTATE_SIG`, and the sparse
pair) have one signature too, compiled or loaded on their first call
(:func:`_on_first_call`): a model on the forward route does not pay for them.

The kernel integrates, on a uniform grid of `steps` RK4 steps over [0, T],

    q' = G(q) u(t),                      q(0) = q0,            (1)
    Y' = A(t) Y + [B(t) phi_j(t)]_ij,    Y(0) = Y0,            (5)

with u(t) = lam @ phi(t), A = d(G u)/dq and B = G (eq. 6). With Y0 = 0 and
the forcing on, column i*nb + j of Y(T) is the derivative of q(T) with
respect to lam[i, j]; since the sensitivities pass through the same RK4
stages as the state, Y(T) is the exact derivative of the computed end point
(discretisation and differentiation commute for Runge-Kutta methods). With
Y0 = I and the forcing off, Y(t) is the RK4 fundamental matrix Phi(t, 0) of
eq. (7).

The adjoint (backward) sweep gives weighted sums of the same exact
derivatives without forming Y: for weights W[k] (r, n) on the node states,

    G = sum_k W[k] dq_k/dlam,                 shape (r, m nb),

in one forward pass that keeps A and B at every stage state (the tape,
:func:`rk4_tape`) and one backward pass of r x n costates through the
transposed RK4 stages (:func:`rk4_costates`), the discrete adjoint of the
explicit RK4 step. With W = 0 except W[steps] = C = dk/dq at q(T), G is the
integral term C(T) S(T) of the Jacobian (8); with W[k] = w_k grad c(q_k)
(quadrature weights w_k) it is the gradient of the running cost
sum_k w_k c(q_k) over the control coefficients; rows stack, so one sweep
serves the Jacobian and a running cost together, and W = I at q(T) gives
S(T) itself. The sweep's cost grows with r and n; of the m nb coefficients
only the tape's controls u = lam phi and one final product with the basis
samples depend on it, while the forward route carries n x m nb
sensitivities (on the car with r = 3 the sweep is the faster route from 2
harmonics on: ``mobman.bench.jacobian_routes``). ``rk4_adjoint`` is
compiled on its first call for the types it is given.

``rk4_sparse_tape`` and ``rk4_sparse_costates`` are the same sweep on the
model's sparsity pattern, a constant of the header (``PA_``, ``PB_``: the
entries of A and B that :func:`mobman.kernel.sparsity` found nonzero): the
tape keeps only those entries, and the costates multiply only by them, in
loops over the constant pattern that the compiler unrolls (a test per
entry costs more than it saves). The tape says whether the pattern held
(every other entry zero at every stage); :class:`mobman.kinematics.
EndogenousKinematics` takes this route for its Jacobian from
``ADJOINT_FROM_COEFFICIENTS`` control coefficients on.
"""

import numba
import numpy as np

# MOBMAN-KERNEL-START

_VEC = numba.types.Array(numba.float64, 1, "A", readonly=True)
_MAT = numba.types.Array(numba.float64, 2, "A", readonly=True)
_GRID = numba.types.Array(numba.float64, 2, "C", readonly=True)
#: Signature of rk4_states and rk4_sensitivities: (c, q0, lam, phi, h).
STATE_SIG = (_VEC, _VEC, _MAT, _GRID, numba.float64)


def _on_first_call(sig):
    """``numba.njit(cache=CACHE)`` for the one signature `sig`, compiled (or
    loaded from the cache) on the function's first call, not on import.

    The adjoint sweep's functions: a model on the forward route never calls
    them, and they are more than half of a kernel's compilation (about 6 of
    10 s on the car), which a first build would otherwise pay for every
    kernel. The first call compiles `sig` and disables any other
    compilation (as an eager signature does: arrays of other layouts or
    flags are converted, not compiled for), then puts the dispatcher in the
    wrapper's place in this module. :mod:`mobman.kernel` gives the
    dispatcher (``.dispatcher``) a cache whose unreadable files are a miss.
    """
    def wrap(fn):
        dispatcher = numba.njit(cache=CACHE)(fn)

        def first_call(*args):
            if not first_call.compiled:
                dispatcher.compile(sig)
                dispatcher.disable_compile()
                first_call.compiled = True
                fn.__globals__[fn.__name__] = dispatcher
            return dispatcher(*args)

        first_call.__name__, first_call.__doc__ = fn.__name__, fn.__doc__
        first_call.dispatcher, first_call.signature = dispatcher, sig
        first_call.compiled = False
        return first_call
    return wrap


@numba.njit(inline="always")
def _rk4(c, q0, lam, phi, h, Y0, forced, store, ncol):
    n, m = N_, M_
    nb = NB_ if NB_ > 0 else lam.shape[1]   # NB_ = 0: a run-time size
    steps = (phi.shape[0] - 1) // 2
    traj = np.empty((steps + 1, n))
    Ys = np.empty((steps + 1 if store else 1, n, ncol))
    q = q0.copy()
    Y = Y0.copy()
    qs = q0.copy()
    Yst = Y0.copy()
    kq = np.zeros((4, n))
    kY = np.zeros((4, n, ncol))
    B = np.zeros((n, m))
    A = np.zeros((n, n))
    u = np.zeros(m)
    traj[0] = q0
    Ys[0] = Y0
    for k in range(steps):
        for s in range(4):
            # stage s sits at t_k + w and uses the slope of stage s - 1
            if s == 0:
                w, row = 0.0, 2 * k
            elif s < 3:
                w, row = 0.5 * h, 2 * k + 1
            else:
                w, row = h, 2 * k + 2
            if s > 0:
                for a in range(n):
                    qs[a] = q[a] + w * kq[s - 1, a]
                    for col in range(ncol):
                        Yst[a, col] = Y[a, col] + w * kY[s - 1, a, col]
            for i in range(m):
                acc = 0.0
                for j in range(nb):
                    acc += lam[i, j] * phi[row, j]
                u[i] = acc
            fields(qs, u, c, B, A)  # noqa: F821 (bound per model)
            for a in range(n):
                acc = 0.0
                for i in range(m):
                    acc += B[a, i] * u[i]
                kq[s, a] = acc
                for col in range(ncol):
                    kY[s, a, col] = 0.0
                # A and B are sparse for most platforms: skip the zeros
                for b in range(n):
                    aab = A[a, b]
                    if aab != 0.0:
                        for col in range(ncol):
                            kY[s, a, col] += aab * Yst[b, col]
                if forced:
                    for i in range(m):
                        bai = B[a, i]
                        if bai != 0.0:
                            for j in range(nb):
                                kY[s, a, i * nb + j] += bai * phi[row, j]
        h6 = h / 6.0
        for a in range(n):
            q[a] += h6 * (kq[0, a] + 2.0 * kq[1, a] + 2.0 * kq[2, a] + kq[3, a])
            traj[k + 1, a] = q[a]
            for col in range(ncol):
                Y[a, col] += h6 * (kY[0, a, col] + 2.0 * kY[1, a, col]
                                   + 2.0 * kY[2, a, col] + kY[3, a, col])
        qs[:] = q
        Yst[:, :] = Y
        if store:
            Ys[k + 1] = Y
    if not store:
        Ys[0] = Y
    return traj, Ys


@numba.njit(cache=CACHE)
def rk4(c, q0, lam, phi, h, Y0, forced, store):
    """Integrate q and Y with RK4; returns (q at the grid, Y at T or grid).

    c : platform parameters; q0 : (n,); lam : (m, nb) coefficients;
    phi : (2 steps + 1, nb) basis at grid points and half steps; h : step;
    Y0 : (n, ncol); forced : add B phi_j (ncol = m nb); store : keep Y at
    every grid point (shape (steps + 1, n, ncol)) instead of only at T.
    """
    return _rk4(c, q0, lam, phi, h, Y0, forced, store, Y0.shape[1])


@numba.njit([STATE_SIG], cache=CACHE)
def rk4_states(c, q0, lam, phi, h):
    """The posture at the grid points, shape (steps + 1, n)."""
    return _rk4(c, q0, lam, phi, h, np.zeros((N_, 0)), False, False, 0)[0]


@numba.njit([STATE_SIG], cache=CACHE)
def rk4_sensitivities(c, q0, lam, phi, h):
    """(q at the grid, dq(T)/dlam of shape (n, m nb))."""
    ncol = M_ * (NB_ if NB_ > 0 else lam.shape[1])
    traj, Ys = _rk4(c, q0, lam, phi, h, np.zeros((N_, ncol)), True, False,
                    ncol)
    return traj, Ys[0]


#: Signature of rk4_costates: (As, Bts, phi, h, W).
_TAPE = numba.types.Array(numba.float64, 4, "C", readonly=True)
_WEIGHTS = numba.types.Array(numba.float64, 3, "A", readonly=True)
COSTATE_SIG = (_TAPE, _TAPE, _GRID, numba.float64, _WEIGHTS)


@numba.njit(inline="always")
def _tape(c, q0, lam, phi, h):
    """States on the grid and A, B at every stage state (the same stages
    and the same arithmetic as _rk4, so the states are bit-identical)."""
    n, m = N_, M_
    nb = NB_ if NB_ > 0 else lam.shape[1]
    steps = (phi.shape[0] - 1) // 2
    traj = np.empty((steps + 1, n))
    As = np.empty((steps, 4, n, n))
    Bts = np.empty((steps, 4, m, n))
    q = q0.copy()
    qs = q0.copy()
    kq = np.zeros((4, n))
    B = np.zeros((n, m))
    A = np.zeros((n, n))
    u = np.zeros(m)
    traj[0] = q0
    for k in range(steps):
        for s in range(4):
            if s == 0:
                w, row = 0.0, 2 * k
            elif s < 3:
                w, row = 0.5 * h, 2 * k + 1
            else:
                w, row = h, 2 * k + 2
            if s > 0:
                for a in range(n):
                    qs[a] = q[a] + w * kq[s - 1, a]
            for i in range(m):
                acc = 0.0
                for j in range(nb):
                    acc += lam[i, j] * phi[row, j]
                u[i] = acc
            fields(qs, u, c, B, A)  # noqa: F821 (bound per model)
            for a in range(n):
                acc = 0.0
                for i in range(m):
                    bai = B[a, i]
                    Bts[k, s, i, a] = bai
                    acc += bai * u[i]
                kq[s, a] = acc
                for b in range(n):
                    As[k, s, a, b] = A[a, b]
        h6 = h / 6.0
        for a in range(n):
            q[a] += h6 * (kq[0, a] + 2.0 * kq[1, a] + 2.0 * kq[2, a] + kq[3, a])
            traj[k + 1, a] = q[a]
        qs[:] = q
    return traj, As, Bts


@numba.njit(inline="always")
def _costates(As, Bts, phi, h, W):
    """sum_k W[k] dq_k/dlam by the discrete adjoint of the RK4 steps.

    Backward through step k (state q_k, stage states X_s = q_k + w_s k_{s-1},
    slopes k_s = f(X_s)), with L the costate of q_{k+1}: the slope bars
    start at (1, 2, 2, 1) h / 6 L; from the last stage down, the bar of X_s
    is mu = kbar_s A_s, it adds to the bar of q_k and, times w_s, to the
    bar of k_{s-1}; the coefficients' bar gains kbar_s B_s phi(t_s). The
    bars kbar_s B_s are summed per basis row first (t_k + h/2 has two
    stages, t_k + h the last of step k and the first of step k + 1) and
    multiplied by the basis samples once, at the end, so the sweep itself
    does not grow with the number of harmonics. The costate of q_k is the
    bar of q_k plus W[k]. The products with A are dense: on the car a
    dense row of n entries is cheaper than a test per entry (measured).
    """
    n, m = N_, M_
    steps = As.shape[0]
    nb = NB_ if NB_ > 0 else phi.shape[1]
    r, last = W.shape[1], W.shape[0] - 1
    if (As.shape[1] != 4 or As.shape[2] != n or As.shape[3] != n
            or Bts.shape[0] != steps or Bts.shape[1] != 4
            or Bts.shape[2] != m or Bts.shape[3] != n):
        raise ValueError("As, Bts must be the tape of rk4_tape: shapes "
                         "(steps, 4, n, n) and (steps, 4, m, n)")
    if phi.shape[0] != 2 * steps + 1 or phi.shape[1] != nb:
        raise ValueError("phi must have shape (2 steps + 1, nb), the "
                         "samples the tape was integrated with")
    if (last != 0 and last != steps) or W.shape[2] != n:
        raise ValueError("W must have shape (steps + 1, r, n) or (1, r, n)")
    L = np.empty((r, n))
    for rho in range(r):
        for a in range(n):
            L[rho, a] = W[last, rho, a]
    qbar = np.empty((r, n))
    kbar = np.empty((r, n))           # the bar of the slope of this stage
    knext = np.empty((r, n))          # and of the stage before
    gr = np.zeros((phi.shape[0], r * m))   # coefficient bars per basis row
    h6 = h / 6.0
    for k in range(steps - 1, -1, -1):
        for rho in range(r):
            for a in range(n):
                qbar[rho, a] = L[rho, a]
                kbar[rho, a] = h6 * L[rho, a]
        for s in range(3, -1, -1):
            row = 2 * k + (s + 1) // 2
            w = h if s == 3 else 0.5 * h      # X_s = q_k + w k_{s-1}
            c = h6 if s == 1 else 2.0 * h6   # kbar_{s-1} = c L + w mu
            for rho in range(r):
                for i in range(m):
                    acc = 0.0
                    for a in range(n):
                        acc += kbar[rho, a] * Bts[k, s, i, a]
                    gr[row, rho * m + i] += acc
                for b in range(n):            # mu = kbar_s A_s, dense
                    acc = 0.0
                    for a in range(n):
                        acc += kbar[rho, a] * As[k, s, a, b]
                    qbar[rho, b] += acc
                    knext[rho, b] = c * L[rho, b] + w * acc
            kbar, knext = knext, kbar         # (unused after the first stage)
        if last == 0:                 # a weight on q(T) only
            for rho in range(r):
                for a in range(n):
                    L[rho, a] = qbar[rho, a]
        else:
            for rho in range(r):
                for a in range(n):
                    L[rho, a] = qbar[rho, a] + W[k, rho, a]
    # G[rho, i nb + j] = sum over rows of gr[row, rho m + i] phi[row, j]
    return np.dot(gr.T, phi).reshape((r, m * nb))


@_on_first_call(STATE_SIG)
def rk4_tape(c, q0, lam, phi, h):
    """(q at the grid, As, Bts): the forward pass of the adjoint sweep.

    As (steps, 4, n, n) holds A = d(G u)/dq and Bts (steps, 4, m, n) the
    transpose of B = G (eq. 6) at the four stage states of every step
    (the tape of :func:`rk4_costates`); the states are
    those of rk4_states, bit for bit.
    """
    return _tape(c, q0, lam, phi, h)


@_on_first_call(COSTATE_SIG)
def rk4_costates(As, Bts, phi, h, W):
    """G = sum_k W[k] dq_k/dlam, shape (r, m nb), from the tape of rk4_tape.

    W : (steps + 1, r, n) weights of the node states q_0 .. q_steps, or
    (1, r, n): a weight on q(T) only (W[0] is then the weight of q_steps;
    the Jacobian's C(T)). Column i nb + j is the derivative along
    lam[i, j], as in rk4_sensitivities; G is the exact derivative of the
    discrete RK4 map, as Y is.
    """
    return _costates(As, Bts, phi, h, W)


@numba.njit(cache=CACHE)
def rk4_adjoint(c, q0, lam, phi, h, W):
    """(q at the grid, sum_k W[k] dq_k/dlam): rk4_tape then rk4_costates.

    For weights known before the integration; weights that depend on the
    states (C at q(T), a running cost's gradient along q) take the two
    calls, with the weights formed in between.
    """
    traj, As, Bts = _tape(c, q0, lam, phi, h)
    return traj, _costates(As, Bts, phi, h, W)




# The model's sparsity pattern, fixed in the header (mobman.kernel.sparsity):
# PA_ lists the (row, column) entries of A that may be nonzero, NA_ of them,
# PB_ and NB2_ those of B (a list is ((0, 0),) when empty, so that it stays
# a tuple of pairs). ZA_, ZB_ (NZA_, NZB_ of them): the other entries.
ZA_ = tuple((a, b) for a in range(N_) for b in range(N_)
            if (a, b) not in PA_[:NA_])
ZB_ = tuple((a, i) for a in range(N_) for i in range(M_)
            if (a, i) not in PB_[:NB2_])
NZA_, NZB_ = len(ZA_), len(ZB_)
ZA_, ZB_ = ZA_ or ((0, 0),), ZB_ or ((0, 0),)


@_on_first_call(STATE_SIG)
def rk4_sparse_tape(c, q0, lam, phi, h):
    """(q at the grid, tape, held): rk4_tape keeping only the pattern.

    tape (steps, 4, NA_ + NB2_) holds, at the four stage states of every
    step, A at the pattern's entries PA_, then B at PB_; the states are
    those of rk4_states, bit for bit. held is False if an entry outside the
    pattern was nonzero (or NaN) at a stage: the tape is then not the
    derivative, and the caller must not use it (:mod:`mobman.kinematics`
    then takes the forward route).
    """
    n, m = N_, M_
    nb = NB_ if NB_ > 0 else lam.shape[1]
    steps = (phi.shape[0] - 1) // 2
    traj = np.empty((steps + 1, n))
    tape = np.empty((steps, 4, NA_ + NB2_))
    q = q0.copy()
    qs = q0.copy()
    kq = np.zeros((4, n))
    B = np.zeros((n, m))
    A = np.zeros((n, n))
    u = np.zeros(m)
    bad = False
    traj[0] = q0
    for k in range(steps):
        for s in range(4):
            if s == 0:
                w, row = 0.0, 2 * k
            elif s < 3:
                w, row = 0.5 * h, 2 * k + 1
            else:
                w, row = h, 2 * k + 2
            if s > 0:
                for a in range(n):
                    qs[a] = q[a] + w * kq[s - 1, a]
            for i in range(m):
                acc = 0.0
                for j in range(nb):
                    acc += lam[i, j] * phi[row, j]
                u[i] = acc
            fields(qs, u, c, B, A)  # noqa: F821 (bound per model)
            for a in range(n):
                acc = 0.0
                for i in range(m):
                    acc += B[a, i] * u[i]
                kq[s, a] = acc
            for t in range(NZA_):   # no branch: NaN != 0 is True too
                bad |= A[ZA_[t][0], ZA_[t][1]] != 0.0
            for t in range(NZB_):
                bad |= B[ZB_[t][0], ZB_[t][1]] != 0.0
            for t in range(NA_):
                tape[k, s, t] = A[PA_[t][0], PA_[t][1]]
            for t in range(NB2_):
                tape[k, s, NA_ + t] = B[PB_[t][0], PB_[t][1]]
        h6 = h / 6.0
        for a in range(n):
            q[a] += h6 * (kq[0, a] + 2.0 * kq[1, a] + 2.0 * kq[2, a] + kq[3, a])
            traj[k + 1, a] = q[a]
        qs[:] = q
    return traj, tape, not bad


@numba.njit(inline="always")
def _sparse_costates(tape, phi, h, W, r):
    """The body of rk4_sparse_costates for r rows of weights (inlined with
    a constant r where the caller has one, so its loops unroll)."""
    n, m = N_, M_
    steps = tape.shape[0]
    nb = NB_ if NB_ > 0 else phi.shape[1]
    last = W.shape[0] - 1
    L = np.empty((r, n))
    for rho in range(r):
        for a in range(n):
            L[rho, a] = W[last, rho, a]
    qbar = np.empty((r, n))
    kbar = np.empty((r, n))          # the bar of the slope of this stage
    mu = np.empty(n)
    gr = np.zeros((phi.shape[0], r * m))   # coefficient bars per basis row
    h6 = h / 6.0
    for k in range(steps - 1, -1, -1):
        for rho in range(r):
            for a in range(n):
                qbar[rho, a] = L[rho, a]
                kbar[rho, a] = h6 * L[rho, a]
        for s in range(3, -1, -1):
            row = 2 * k + (s + 1) // 2
            w = h if s == 3 else 0.5 * h      # X_s = q_k + w k_{s-1}
            cs = h6 if s == 1 else 2.0 * h6   # kbar_{s-1} = cs L + w mu
            for rho in range(r):
                for t in range(NB2_):
                    gr[row, rho * m + PB_[t][1]] += (tape[k, s, NA_ + t]
                                                     * kbar[rho, PB_[t][0]])
                for b in range(n):            # mu = kbar_s A_s, the pattern
                    mu[b] = 0.0
                for t in range(NA_):
                    mu[PA_[t][1]] += tape[k, s, t] * kbar[rho, PA_[t][0]]
                for b in range(n):            # (kbar of stage 0: unused)
                    qbar[rho, b] += mu[b]
                    kbar[rho, b] = cs * L[rho, b] + w * mu[b]
        if last == 0:
            for rho in range(r):
                for a in range(n):
                    L[rho, a] = qbar[rho, a]
        else:
            for rho in range(r):
                for a in range(n):
                    L[rho, a] = qbar[rho, a] + W[k, rho, a]
    return np.dot(gr.T, phi).reshape((r, m * nb))


_STAGES = numba.types.Array(numba.float64, 3, "C", readonly=True)
#: Signature of rk4_sparse_costates: (tape, phi, h, W).
SPARSE_COSTATE_SIG = (_STAGES, _GRID, numba.float64, _WEIGHTS)


@_on_first_call(SPARSE_COSTATE_SIG)
def rk4_sparse_costates(tape, phi, h, W):
    """rk4_costates on the tape of rk4_sparse_tape: G, shape (r, m nb).

    The same discrete adjoint of the RK4 steps as :func:`rk4_costates`
    (see :func:`_costates`), with the products kbar_s A_s and kbar_s B_s
    over the pattern's entries only: the pattern is a constant of the
    compiled module, so the loops over it unroll and no entry is tested;
    r = 3 (a position) and r = 4 are compiled with r fixed as well. W as
    in rk4_costates.
    """
    steps = tape.shape[0]
    nb = NB_ if NB_ > 0 else phi.shape[1]
    r, last = W.shape[1], W.shape[0] - 1
    if tape.shape[1] != 4 or tape.shape[2] != NA_ + NB2_:
        raise ValueError("tape must be the tape of rk4_sparse_tape: shape "
                         "(steps, 4, entries of the pattern)")
    if phi.shape[0] != 2 * steps + 1 or phi.shape[1] != nb:
        raise ValueError("phi must have shape (2 steps + 1, nb), the "
                         "samples the tape was integrated with")
    if (last != 0 and last != steps) or W.shape[2] != N_:
        raise ValueError("W must have shape (steps + 1, r, n) or (1, r, n)")
    if r == 3:
        return _sparse_costates(tape, phi, h, W, 3)
    if r == 4:
        return _sparse_costates(tape, phi, h, W, 4)
    return _sparse_costates(tape, phi, h, W, r)
