"""The adjoint (backward) sweep of the RK4 kernel against the forward route.

The sweep (``rk4_tape`` then ``rk4_costates`` of :mod:`mobman.kernel_template`)
must give the exact derivative of the discrete RK4 map, as the forward
sensitivities (5) do: the Jacobian (8) to 1e-12 relative, and the gradient of
a running cost sum_k w_k c(q_k) both to the forward sensitivities stored at
every node and to central differences.
"""

import types
from pathlib import Path

import numba
import numpy as np
import pytest

from mobman import kernel, model, paper
from mobman.kinematics import ADJOINT_FROM_COEFFICIENTS, EndogenousKinematics

HARMONICS = (1, 2, 5)
ROBOTS = ("car", "unicycle")
UNICYCLE_Q0 = (1.0, -0.5, 0.3)
#: Finite-difference step and agreement of the running-cost gradient.
FD_STEP = 1e-5
FD_TOL = 1e-7
EXACT_TOL = 1e-12


def kinematics(robot, harmonics):
    if robot == "car":
        return paper.kinematics("P", harmonics=harmonics)
    return EndogenousKinematics(model.unicycle_with_rtr_arm(), UNICYCLE_Q0,
                                harmonics=harmonics)


def configurations(kin, count=3, seed=18):
    """The paper's p0 (car, 2 harmonics) or zero-free seeded random p."""
    rng = np.random.default_rng(seed + kin.size)
    ps = [rng.normal(scale=0.8, size=kin.size) for _ in range(count)]
    if kin.robot.platform.n == 4 and kin.basis.harmonics == 2:
        ps[0] = paper.initial_configuration()
    return ps


def grid(kin, p):
    pl = kin.robot.platform
    lam = np.ascontiguousarray(p[:kin._nu].reshape(pl.m, kin.basis.size))
    return pl.params, kin._q0k, lam, kin._phi, kin.T / kin.steps


def adjoint_jacobian(kin, p):
    """J = [C S, D], eq. (8), with C S by the backward sweep."""
    arm, nu, k = kin.robot.arm, kin._nu, kin._kernel
    c, q0, lam, phi, h = grid(kin, p)
    q, As, Bts = k.rk4_tape(c, q0, lam, phi, h)
    x = p[nu:]
    C = np.empty((1, arm.r, kin.robot.platform.n))
    arm.k_q(q[-1], x, arm.params, C[0])
    J = np.empty((arm.r, kin.size))
    arm.k_x(q[-1], x, arm.params, J[:, nu:])
    J[:, :nu] = k.rk4_costates(As, Bts, phi, h, C)
    return J


def relative(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


@pytest.mark.parametrize("harmonics", HARMONICS)
@pytest.mark.parametrize("robot", ROBOTS)
def test_adjoint_jacobian_equals_forward(robot, harmonics):
    """The dense sweep against the sensitivity route (the reference)."""
    kin = kinematics(robot, harmonics)
    fwd = routes(robot, harmonics)[0]
    assert not fwd.adjoint_route
    for p in configurations(kin):
        assert relative(adjoint_jacobian(kin, p), fwd.jacobian(p)) < EXACT_TOL


@pytest.mark.parametrize("robot", ROBOTS)
def test_tape_states_are_the_state_kernel(robot):
    kin = kinematics(robot, 2)
    p = configurations(kin)[1]
    q, As, Bts = kin._kernel.rk4_tape(*grid(kin, p))
    n, m = kin.robot.platform.n, kin.robot.platform.m
    assert np.array_equal(q, kin._kernel.rk4_states(*grid(kin, p)))
    assert As.shape == (kin.steps, 4, n, n)
    assert Bts.shape == (kin.steps, 4, m, n)


def running_cost(q):
    """Two smooth costs per node, (sin q1 + q2^2, q1 cos q3), and their
    gradients along q: values (K, 2), gradients (K, 2, n)."""
    n = q.shape[1]
    value = np.stack([np.sin(q[:, 0]) + q[:, 1] ** 2,
                      q[:, 0] * np.cos(q[:, 2])], axis=1)
    grad = np.zeros((len(q), 2, n))
    grad[:, 0, 0] = np.cos(q[:, 0])
    grad[:, 0, 1] = 2.0 * q[:, 1]
    grad[:, 1, 0] = np.cos(q[:, 2])
    grad[:, 1, 2] = -q[:, 0] * np.sin(q[:, 2])
    return value, grad


def trapezoid(kin):
    w = np.full(kin.steps + 1, kin.T / kin.steps)
    w[[0, -1]] *= 0.5
    return w


@pytest.mark.parametrize("harmonics", HARMONICS)
@pytest.mark.parametrize("robot", ROBOTS)
def test_running_cost_gradient(robot, harmonics):
    """W[k] = w_k grad c(q_k): the sweep's G is the gradient of
    sum_k w_k c(q_k) over the coefficients (forward route and differences)."""
    kin = kinematics(robot, harmonics)
    k, w = kin._kernel, trapezoid(kin)
    n, ncol = kin.robot.platform.n, kin._nu
    for p in configurations(kin, count=2):
        c, q0, lam, phi, h = grid(kin, p)
        q = k.rk4_states(c, q0, lam, phi, h)
        W = w[:, None, None] * running_cost(q)[1]
        traj, G = k.rk4_adjoint(c, q0, lam, phi, h, W)
        assert np.array_equal(traj, q)
        # the same from the tape, and the forward sensitivities at every node
        _, As, Bts = k.rk4_tape(c, q0, lam, phi, h)
        assert relative(k.rk4_costates(As, Bts, phi, h, W), G) < 1e-14
        _, Ys = k.rk4(c, q0, lam, phi, h, np.zeros((n, ncol)), True, True)
        assert relative(G, np.einsum("krn,knc->rc", W, Ys)) < EXACT_TOL

        def total(z):
            lz = z.reshape(lam.shape)
            return w @ running_cost(k.rk4_states(c, q0, lz, phi, h))[0]
        fd = np.empty_like(G)
        for col in range(ncol):
            e = np.zeros(ncol)
            e[col] = FD_STEP
            fd[:, col] = (total(lam.ravel() + e)
                          - total(lam.ravel() - e)) / (2 * FD_STEP)
        assert relative(G, fd) < FD_TOL


def test_terminal_weight_is_a_full_weight_at_T():
    """W of shape (1, r, n) is the weight of q(T) alone."""
    kin = kinematics("car", 2)
    p = configurations(kin)[1]
    c, q0, lam, phi, h = grid(kin, p)
    _, As, Bts = kin._kernel.rk4_tape(c, q0, lam, phi, h)
    C = np.random.default_rng(3).normal(size=(1, 3, 4))
    W = np.zeros((kin.steps + 1, 3, 4))
    W[-1] = C[0]
    terminal = kin._kernel.rk4_costates(As, Bts, phi, h, C)
    assert relative(terminal, kin._kernel.rk4_costates(As, Bts, phi, h, W)) < 1e-15
    S = kin._kernel.rk4_sensitivities(c, q0, lam, phi, h)[1]
    assert relative(terminal, C[0] @ S) < EXACT_TOL


@pytest.mark.parametrize("what, match", [
    ("W rows", "W must have shape"),
    ("W columns", "W must have shape"),
    ("phi", "phi must have shape"),
    ("tape", "As, Bts must be the tape"),
])
def test_costates_refuse_mismatched_shapes(what, match):
    kin = kinematics("car", 2)
    c, q0, lam, phi, h = grid(kin, configurations(kin)[1])
    _, As, Bts = kin._kernel.rk4_tape(c, q0, lam, phi, h)
    W = np.zeros((1, 3, 4))
    if what == "W rows":
        W = np.zeros((kin.steps, 3, 4))
    elif what == "W columns":
        W = np.zeros((1, 3, 3))
    elif what == "phi":
        phi = np.ascontiguousarray(phi[:-2])
    else:
        Bts = np.ascontiguousarray(Bts[:-1])
    with pytest.raises(ValueError, match=match):
        kin._kernel.rk4_costates(As, Bts, phi, h, W)


def test_jacobian_routes_table():
    """The bench's table of both routes: the columns, the agreement, a
    crossover that is one of the harmonics timed (or None)."""
    from mobman import bench
    table = bench.jacobian_routes(harmonics=(1, 2), repeat=2, number=1,
                                  points=2)
    assert list(table.harmonics) == [1, 2]
    assert list(table.coordinates) == [9, 13]
    assert list(table.coefficients) == [6, 10]
    for name in ("kin_jacobian", "kin_adjoint", "forward", "adjoint",
                 "dense_adjoint", "endpoint", "tape", "costates"):
        assert (table[f"{name}_us"] > 0).all()
    assert (table.deviation < EXACT_TOL).all()
    assert table.attrs["crossover"] in (None, 1, 2)
    assert table.attrs["crossover_coefficients"] in (None, 6, 10)
    with pytest.raises(ValueError, match="repeat"):
        bench.jacobian_routes(harmonics=(2,), repeat=0)


def test_jacobian_routes_without_the_dense_sweep():
    """dense=False (notebook 02): the dense sweep is not timed (NaN, not a
    number that looks measured); the other routes are."""
    from mobman import bench
    table = bench.jacobian_routes(harmonics=(2,), repeat=2, number=1,
                                  points=2, dense=False)
    assert table.dense_adjoint_us.isna().all()
    assert table.dense_adjoint_over_kin_jacobian.isna().all()
    for name in ("kin_jacobian", "kin_adjoint", "forward", "adjoint"):
        assert (table[f"{name}_us"] > 0).all()
    assert (table.deviation < EXACT_TOL).all()


@pytest.mark.parametrize("robot", ROBOTS)
def test_identity_weight_gives_the_sensitivities(robot):
    """W = I at q(T) (r = n) gives S = dq(T)/dlam itself, and stacked rows
    (the Jacobian's C and a running cost) give each row's sweep in one."""
    kin = kinematics(robot, 2)
    k, n = kin._kernel, kin.robot.platform.n
    c, q0, lam, phi, h = grid(kin, configurations(kin)[1])
    q, As, Bts = k.rk4_tape(c, q0, lam, phi, h)
    S = k.rk4_sensitivities(c, q0, lam, phi, h)[1]
    assert relative(k.rk4_costates(As, Bts, phi, h, np.eye(n)[None]), S) \
        < EXACT_TOL
    running = trapezoid(kin)[:, None, None] * running_cost(q)[1]
    C = np.random.default_rng(4).normal(size=(3, n))
    both = np.concatenate([np.zeros((kin.steps + 1, 3, n)), running], axis=1)
    both[-1, :3] = C
    G = k.rk4_costates(As, Bts, phi, h, both)
    assert relative(G[:3], C @ S) < EXACT_TOL
    assert relative(G[3:], k.rk4_costates(As, Bts, phi, h, running)) < 1e-14


# --- the sparse sweep and the route of kin.jacobian ------------------------

def routes(robot, harmonics):
    """The same kinematics on the forward and on the adjoint route."""
    kin = kinematics(robot, harmonics)
    return [EndogenousKinematics(kin.robot, kin.q0, harmonics=harmonics,
                                 route=route)
            for route in ("forward", "adjoint")]


def test_car_sparsity_pattern():
    """The entries of A and B that eq. (31) makes nonzero, and no other."""
    pa, pb = kernel.sparsity(model.kinematic_car())
    assert pa == ((0, 2), (0, 3), (1, 2), (1, 3), (2, 3))
    assert pb == ((0, 0), (1, 0), (2, 0), (3, 1))
    k = paper.kinematics("P").kernel
    assert (k.PA_, k.NA_, k.PB_, k.NB2_) == (pa, 5, pb, 4)


@pytest.mark.parametrize("harmonics", HARMONICS)
@pytest.mark.parametrize("robot", ROBOTS)
def test_sparse_sweep_equals_dense_sweep(robot, harmonics):
    """The sparse tape keeps the pattern's entries of the dense one (the
    states bit for bit), and the sparse costates give the dense G."""
    kin = kinematics(robot, harmonics)
    k = kin.kernel
    for p in configurations(kin, count=2):
        c, q0, lam, phi, h = grid(kin, p)
        q, As, Bts = k.rk4_tape(c, q0, lam, phi, h)
        qs, tape, held = k.rk4_sparse_tape(c, q0, lam, phi, h)
        assert held and np.array_equal(qs, q)
        pa, pb = np.array(k.PA_[:k.NA_]), np.array(k.PB_[:k.NB2_])
        assert np.array_equal(tape[..., :k.NA_], As[..., pa[:, 0], pa[:, 1]])
        assert np.array_equal(tape[..., k.NA_:], Bts[..., pb[:, 1], pb[:, 0]])
        for r in (1, 3, 4, 6):     # r = 3 and 4 compiled apart, the others
            W = np.random.default_rng(r).normal(size=(kin.steps + 1, r,
                                                      kin.robot.platform.n))
            for w in (W, W[-1:]):
                assert relative(k.rk4_sparse_costates(tape, phi, h, w),
                                k.rk4_costates(As, Bts, phi, h, w)) < 1e-14


def test_sparse_costates_refuse_a_foreign_tape():
    kin = kinematics("car", 2)
    c, q0, lam, phi, h = grid(kin, configurations(kin)[1])
    _, tape, _ = kin.kernel.rk4_sparse_tape(c, q0, lam, phi, h)
    W = np.zeros((1, 3, 4))
    with pytest.raises(ValueError, match="tape must be the tape"):
        kin.kernel.rk4_sparse_costates(np.ascontiguousarray(tape[..., 1:]),
                                       phi, h, W)
    with pytest.raises(ValueError, match="W must have shape"):
        kin.kernel.rk4_sparse_costates(tape, phi, h, np.zeros((2, 3, 4)))


class _LazyNumba:
    """numba, but ``njit([signature], ...)`` drops the eager signature, so a
    kernel function compiles on its first call only."""

    def __getattr__(self, name):
        return getattr(numba, name)

    @staticmethod
    def njit(*args, **kwargs):
        if args and not callable(args[0]):
            args = args[1:]
        return numba.njit(*args, **kwargs)


def _kernel_compiled_on_call(fields, sizes):
    """kernel._compile_in_memory, the same template and header, with every
    function compiled on its first call (the two state kernels too, which
    _compile_in_memory compiles at import)."""
    mod = types.ModuleType("mobman_kernel_in_memory_lazy")
    mod.__dict__.update(numba=_LazyNumba(), np=np, _fields=fields)
    exec(compile(kernel._header(*sizes, False) + kernel._body(),
                 str(kernel._TEMPLATE), "exec"), mod.__dict__)
    return mod


def test_a_pattern_that_does_not_hold_is_reported():
    """A kernel compiled with an entry of A missing from the pattern says
    so (held False) where that entry is nonzero."""
    pl = model.kinematic_car()
    pa, pb = kernel.sparsity(pl)
    # Only rk4_sparse_tape is called: compiling it alone instead of also
    # the two eager state kernels of _compile_in_memory checks the same
    # compiled code of the template with the same header.
    k = _kernel_compiled_on_call(pl.fields, (pl.n, pl.m, 3, (pa[1:], pb)))
    kin = paper.kinematics("P", harmonics=1)
    p = configurations(kin)[1]
    c, q0, lam, phi, h = grid(kin, p)
    assert not k.rk4_sparse_tape(c, q0, lam, phi, h)[2]
    assert kin.kernel.rk4_sparse_tape(c, q0, lam, phi, h)[2]


def test_the_route_falls_back_to_the_forward_one(monkeypatch):
    """held False: kin.jacobian integrates the sensitivities instead."""
    fwd, adj = routes("car", 2)
    real = adj.kernel

    class Refusing:
        def __getattr__(self, name):
            return getattr(real, name)

        def rk4_sparse_tape(self, *args):
            q, tape, _ = real.rk4_sparse_tape(*args)
            return q, tape, False

        def rk4_sparse_costates(self, *args):
            raise AssertionError("the tape was used")
    adj._kernel = Refusing()
    p = configurations(adj)[1]
    assert np.array_equal(adj.jacobian(p), fwd.jacobian(p))
    assert np.array_equal(adj.evaluate(p).S, fwd.evaluate(p).S)


@pytest.mark.parametrize("robot", ROBOTS)
def test_routes_agree_on_both_sides_of_the_crossover(robot):
    """route="auto" picks the adjoint route from ADJOINT_FROM_COEFFICIENTS
    control coefficients on; both routes give J, S, the extended Jacobian
    and the mobility matrix to 1e-12 on either side."""
    H = (ADJOINT_FROM_COEFFICIENTS // 2 - 1) // 2     # m nb = 2 (2 H + 1)
    for harmonics in sorted({max(H - 1, 1), max(H, 1), H + 1, H + 2}):
        base = kinematics(robot, harmonics)
        assert base.route == "forward"       # DEFAULT_ROUTE
        auto = EndogenousKinematics(base.robot, base.q0, harmonics=harmonics,
                                    route="auto")
        assert auto.adjoint_route == (auto._nu >= ADJOINT_FROM_COEFFICIENTS)
        fwd, adj = routes(robot, harmonics)
        assert adj.adjoint_route and not fwd.adjoint_route
        for p in configurations(auto, count=2):
            J = fwd.jacobian(p)
            assert relative(adj.jacobian(p), J) < EXACT_TOL
            assert relative(auto.jacobian(p), J) < EXACT_TOL
            if auto.robot.extension is not None:   # by the sweep with C_b
                assert adj.evaluate(p)._S is None
                assert relative(adj.extended_jacobian(p),
                                fwd.extended_jacobian(p)) < EXACT_TOL
            assert relative(adj.evaluate(p).S, fwd.evaluate(p).S) < EXACT_TOL
            assert relative(adj.mobility_matrix(p),
                            fwd.mobility_matrix(p)) < EXACT_TOL
            if auto.robot.extension is not None:   # and from S, kept
                adj.forget()
                adj.evaluate(p).S
                assert relative(adj.extended_jacobian(p),
                                fwd.extended_jacobian(p)) < EXACT_TOL


def test_the_paper_size_takes_the_adjoint_route_and_checked_mode_does_not():
    assert not paper.kinematics("P").adjoint_route   # DEFAULT_ROUTE: forward
    base = paper.kinematics("P")
    kin = EndogenousKinematics(base.robot, base.q0, route="auto")
    assert kin.size == 13 and kin.adjoint_route
    assert kin.session().adjoint_route
    checked = kin.checked()
    assert not checked.adjoint_route
    p = paper.initial_configuration()
    assert relative(checked.jacobian(p), kin.jacobian(p)) < EXACT_TOL


def test_route_must_be_one_of_the_routes():
    kin = paper.kinematics("P")
    with pytest.raises(ValueError, match="route must be one of"):
        EndogenousKinematics(kin.robot, kin.q0, route="backward")


def test_jacobian_routes_figure_draws_both_routes():
    """Two lines from the table, two markers from the extra robot's, each
    at its coordinates and times; a table without the columns is refused."""
    import pandas as pd
    from matplotlib.figure import Figure

    from mobman import figures
    table = pd.DataFrame({"robot": "car", "coordinates": [9, 13, 17],
                          "kin_jacobian_us": [50.0, 65.0, 80.0],
                          "kin_adjoint_us": [48.0, 50.0, 52.0]})
    extra = pd.DataFrame({"robot": "panda", "coordinates": [17],
                          "kin_jacobian_us": [70.0], "kin_adjoint_us": [55.0]})
    fig = figures.jacobian_routes_figure(table, extra, title="routes")
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    lines = ax.get_lines()
    assert len(lines) == 4
    assert list(lines[0].get_xdata()) == [9, 13, 17]
    assert list(lines[1].get_ydata()) == [48.0, 50.0, 52.0]
    assert list(lines[3].get_ydata()) == [55.0]
    assert "panda" in lines[3].get_label()
    assert ax.get_ylim()[0] == 0.0
    with pytest.raises(ValueError, match="table must be a non-empty table"):
        figures.jacobian_routes_figure(table.drop(columns="kin_adjoint_us"))
    with pytest.raises(ValueError, match="extra must be"):
        figures.jacobian_routes_figure(table, extra.iloc[:0])


# --- the recorded route timings (notebook 02) ---------------------------------

RECORD = Path(__file__).resolve().parent.parent / "notebooks" / "data"


def test_the_crossover_constant_is_the_recorded_one():
    """ADJOINT_FROM_COEFFICIENTS is the crossover of the committed record
    (measured, not guessed); the record covers bench.RECORD_HARMONICS on
    both robots, and both routes agree to 1e-12 everywhere in it."""
    from mobman import bench
    record = bench.recorded_routes(RECORD)
    assert record.attrs["crossover_coefficients"] == ADJOINT_FROM_COEFFICIENTS
    assert record.attrs["harmonics"] == list(bench.RECORD_HARMONICS)
    assert record.groupby("robot").harmonics.apply(list).map(
        lambda h: h == list(bench.RECORD_HARMONICS)).all()
    assert record.robot.nunique() == 2 and (record.deviation < 1e-12).all()
    assert record.attrs["provenance"]["commit"] and record.attrs["command"]


def test_record_routes_writes_what_recorded_routes_reads(tmp_path):
    from mobman import bench
    table = bench.record_routes(tmp_path / "rec", harmonics=(2,), panda=False)
    back = bench.recorded_routes(tmp_path / "rec")
    cols = ["robot", "harmonics", "coordinates", "kin_jacobian_us", "deviation"]
    assert back[cols].equals(table[cols]) and len(back) == 1
    assert back.attrs["crossover"] == table.attrs["crossover"]
    assert back.attrs["options"] == bench.RECORD_OPTIONS
    assert back.attrs["provenance"]["packages"]["numba"] == numba.__version__
    with pytest.raises(FileNotFoundError, match="--record-routes"):
        bench.recorded_routes(tmp_path / "none")
    with pytest.raises(ValueError, match="harmonics must not be empty"):
        bench.record_routes(tmp_path / "rec2", harmonics=())
