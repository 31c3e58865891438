"""Deformation models: RK4 against the exact solution, rest positions, validation."""

import numpy as np
import pytest
from scipy.linalg import expm

from maxwell_control import MaxwellModel, ParameterError, VoigtModel, ZenerModel, rk4_step

PAPER = dict(M_d=[0.5, 0.5], K_d=[100.0, 100.0], C_d=[2.0, 2.0])


def exact_map(model, dt):
    """(Phi, Gamma) of the exact solution of ds = A s + B F over dt with F held."""
    n3, n = model.A.shape[0], model.B.shape[1]
    aug = np.zeros((n3 + n, n3 + n))
    aug[:n3, :n3] = model.A
    aug[:n3, n3:] = model.B
    E = expm(aug * dt)
    return E[:n3, :n3], E[:n3, n3:]


def exact_step(model, s, force, dt):
    """Exact solution of ds = A s + B F over dt with F held (augmented exponential)."""
    phi, gamma = exact_map(model, dt)
    return phi @ s + gamma @ force


def piecewise_force(k, dt):
    t = k * dt
    if t < 0.5:
        return np.array([0.2, 0.2])
    if t < 0.8:
        return np.array([-0.1, 0.3])
    return np.zeros(2)


@pytest.mark.parametrize(
    "params",
    [
        PAPER,
        dict(M_d=[2, 2], K_d=[1000, 1000], C_d=[2, 2]),
        dict(M_d=[2, 2], K_d=[1000, 1000], C_d=[4, 4]),
    ],
)
def test_rk4_reference_matches_exact_maxwell_solution(params):
    model = MaxwellModel(**params)
    dt = 1e-3
    state = model.initial_state()
    s_exact = np.zeros(6)
    phi, gamma = exact_map(model, dt)
    worst = 0.0
    for k in range(3000):
        F = piecewise_force(k, dt)
        state = model.step(state, F, dt)
        s_exact = phi @ s_exact + gamma @ F
        worst = max(worst, np.abs(state.x - s_exact[:2]).max())
    assert worst < 1e-6
    assert np.abs(state.x).max() > 0.01  # it moved: the comparison is not vacuous


def test_cached_transition_equals_textbook_rk4(rng):
    model = MaxwellModel(**PAPER)
    s = rng.normal(size=6)
    F = rng.normal(size=2)
    phi, gamma = model.transition(1e-3)
    assert np.allclose(
        phi @ s + gamma @ F, rk4_step(model.derivative, s, F, 1e-3), rtol=0, atol=1e-14
    )


@pytest.mark.parametrize(
    "make",
    [
        lambda: MaxwellModel(**PAPER),
        lambda: VoigtModel(**PAPER),
        lambda: ZenerModel(**PAPER, K_e=[30.0, 50.0]),
    ],
    ids=["maxwell", "voigt", "zener"],
)
def test_step_map_is_textbook_rk4_and_the_exact_impulse(make, rng):
    """``step_map(dt) [x; dx; w; I; F]`` against :func:`rk4_step` of ds = A s + B F for
    (x, dx, w) and ``I + dt F`` for the impulse, at seeded states and forces; read-only,
    cached per dt (one object), and a bad dt named. A model built here: its cache starts
    empty."""
    model, dt = make(), 1e-3
    for _ in range(5):
        s, impulse, F = rng.normal(size=6), rng.normal(size=2), rng.normal(size=2)
        out = model.step_map(dt) @ np.concatenate((s, impulse, F))
        assert np.allclose(out[:6], rk4_step(model.derivative, s, F, dt), rtol=0, atol=1e-14)
        assert np.allclose(out[6:], impulse + dt * F, rtol=0, atol=1e-15)
    assert model.step_map(dt) is model.step_map(1e-3)
    assert model.step_map(np.float64(dt)) is model.step_map(np.float64(dt)) is model.step_map(dt)
    assert model.step_map(1) is model.step_map(1) is model.step_map(1.0)  # an int dt too
    assert not model.step_map(dt).flags.writeable
    with pytest.raises(ParameterError, match="dt") as err:
        model.step_map(-1e-3)
    assert err.value.name == "dt"


def test_rk4_error_shrinks_with_fourth_order():
    model = MaxwellModel(**PAPER)
    s0 = np.array([0.01, -0.02, 0.1, 0.05, 0.3, 0.1])
    F = np.array([0.2, -0.1])
    errs = []
    for dt in (4e-3, 2e-3):
        s = s0.copy()
        for _ in range(int(round(0.2 / dt))):
            s = rk4_step(model.derivative, s, F, dt)
        errs.append(np.abs(s - exact_step(model, s0, F, 0.2)).max())
    assert 12.0 < errs[0] / errs[1] < 20.0


def _settle(model, force_steps, total_steps, dt=1e-3, F=(0.2, 0.2)):
    state = model.initial_state()
    for k in range(total_steps):
        state = model.step(state, np.array(F) if k < force_steps else np.zeros(2), dt)
    return state


def test_maxwell_rest_position_is_Cinv_impulse():
    model = MaxwellModel(**PAPER)
    state = _settle(model, 500, 500)
    predicted = model.rest_position(state)
    assert np.allclose(predicted, [0.05, 0.05], rtol=0, atol=1e-9)
    state = _settle(model, 500, 6000)
    assert np.allclose(state.x, predicted, rtol=0, atol=1e-6)
    assert np.allclose(model.rest_position(state), predicted, rtol=0, atol=1e-9)


def test_maxwell_rest_position_does_not_depend_on_M_and_K():
    a = _settle(MaxwellModel(**PAPER), 500, 8000).x
    b = _settle(MaxwellModel([2, 2], [1000, 1000], [2, 2]), 500, 12000).x
    c = _settle(MaxwellModel([2, 2], [1000, 1000], [4, 4]), 500, 12000).x
    assert np.allclose(a, b, rtol=0, atol=1e-5)
    assert np.allclose(c, 0.5 * a, rtol=0, atol=1e-5)


def test_non_diagonal_spd_maxwell_rest_position():
    C = np.array([[2.0, 0.5], [0.5, 1.5]])
    model = MaxwellModel(np.array([[0.5, 0.1], [0.1, 0.4]]), np.array([[100, 20], [20, 80.0]]), C)
    state = _settle(model, 500, 10000)
    assert np.allclose(state.x, np.linalg.solve(C, [0.1, 0.1]), rtol=0, atol=1e-5)


def test_voigt_springs_back_and_zener_returns_slowly():
    voigt = VoigtModel(**PAPER)
    loaded = _settle(voigt, 500, 500)
    assert np.linalg.norm(loaded.x) > 1e-3
    assert np.allclose(_settle(voigt, 500, 5000).x, 0.0, rtol=0, atol=1e-6)
    assert np.all(voigt.rest_position(loaded) == 0.0)
    zener = ZenerModel(**PAPER, K_e=[10.0, 10.0])
    tau = zener.relaxation_time()
    assert np.allclose(tau, 2.0 * 110.0 / 1000.0, rtol=1e-12, atol=0)
    assert np.allclose(_settle(zener, 500, 6000).x, 0.0, rtol=0, atol=1e-5)


@pytest.mark.parametrize(
    "name, kwargs, fragment",
    [
        ("M_d", dict(M_d=[0.5, -0.5], K_d=[100, 100], C_d=[2, 2]), "positive definite"),
        ("K_d", dict(M_d=[0.5, 0.5], K_d=[[100, 1], [0, 100]], C_d=[2, 2]), "symmetric"),
        ("C_d", dict(M_d=[0.5, 0.5], K_d=[100, 100], C_d=[2, 2, 2]), "2 entries"),
        ("C_d", dict(M_d=[0.5, 0.5], K_d=[100, 100], C_d=[2, np.nan]), "finite"),
        ("K_d", dict(M_d=[0.5, 0.5], K_d="stiff", C_d=[2, 2]), "numeric"),
    ],
)
def test_invalid_matrices_raise_value_error_naming_the_parameter(name, kwargs, fragment):
    with pytest.raises(ValueError) as info:
        MaxwellModel(**kwargs)
    assert isinstance(info.value, ParameterError)
    assert info.value.name == name
    assert fragment in str(info.value)


def test_zero_dt_is_rejected():
    with pytest.raises(ParameterError, match="dt"):
        MaxwellModel(**PAPER).transition(0.0)


def test_a_model_is_a_value_its_matrices_are_read_only():
    """Editing ``C_d`` in place would leave ``C_d^-1``, the state matrix and the cached RK4
    maps at the old value (a rest position from one C_d, a motion from another), for every
    controller sharing the model: every matrix of every model is read-only."""
    models = [
        MaxwellModel([0.5, 0.5], [100.0, 100.0], [2.0, 2.0]),
        VoigtModel([0.5, 0.5], [100.0, 100.0], [2.0, 2.0]),
        ZenerModel([0.5, 0.5], [100.0, 100.0], [2.0, 2.0], [50.0, 50.0]),
    ]
    for m in models:
        phi, gamma = m.transition(1e-3)
        arrays = [m.M_d, m.K_d, m.C_d, m.M_d_inv, m.C_d_inv, phi, gamma]
        arrays += [m.K_e] if isinstance(m, ZenerModel) else []
        for a in arrays:
            assert not a.flags.writeable
            with pytest.raises(ValueError):
                a[0, 0] = 4.0
    A = models[0].A  # the copies a caller asks for stay theirs
    A[0, 0] = 1.0
    assert models[0].A[0, 0] == 0.0


def test_force_maps_are_the_models_equations():
    """Against eq. 7 written out, with non-commuting SPD matrices: Maxwell
    ``f_ve = -(K C^-1 M dx + K x)``, ``f_pl = K C^-1 w``; Voigt ``-(C dx + K x)``, 0;
    Zener ``-(K + K_e) x``, ``K w``."""
    rng = np.random.default_rng(3)

    def spd():
        A = rng.normal(size=(3, 3))
        return A @ A.T + 3.0 * np.eye(3)

    M, K, C, Ke = spd(), spd(), spd(), spd()
    Ci = np.linalg.inv(C)
    expected = {
        MaxwellModel(M, K, C): (-K, -K @ Ci @ M, K @ Ci),
        VoigtModel(M, K, C): (-K, -C, np.zeros((3, 3))),
        ZenerModel(M, K, C, Ke): (-(K + Ke), np.zeros((3, 3)), K),
    }
    for model, maps in expected.items():
        for got, want in zip(model.force_maps(), maps, strict=True):
            assert np.allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max(initial=1.0))
