"""Property tests (hypothesis) of the deformation models under random SPD matrices and
random piecewise-constant forces. Settings are bounded and derandomized: CI is
deterministic and fast."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from maxwell_control import MaxwellModel, VoigtModel, ZenerModel, rk4_step

PROPS = settings(
    max_examples=25,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)


@st.composite
def spd(draw, lo: float, hi: float, n: int = 2) -> np.ndarray:
    """An SPD n x n matrix with eigenvalues in [lo, hi] and a random rotation."""
    eig = [draw(st.floats(lo, hi)) for _ in range(n)]
    angle = draw(st.floats(0.0, np.pi))
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s], [s, c]])
    return R @ np.diag(eig) @ R.T


@st.composite
def force_history(draw, n_max: int = 4, nonzero: bool = False):
    """Piecewise-constant force: [(F (2,) N, number of 10 ms blocks)]; ``nonzero``: |F_x|
    >= 0.1 N in every segment."""
    n = draw(st.integers(1, n_max))
    out = []
    for _ in range(n):
        f = np.array([draw(st.floats(-1.0, 1.0)), draw(st.floats(-1.0, 1.0))])
        if nonzero:
            f[0] = np.copysign(max(abs(f[0]), 0.1), f[0])
        out.append((f, draw(st.integers(1, 30))))
    return out


def run(model, history, dt=1e-3, block=10):
    state = model.initial_state()
    for f, blocks in history:
        for _ in range(blocks * block):
            state = model.step(state, f, dt)
    return state


def settle(model, state, dt=1e-3, seconds=600.0):
    """Iterate the force-free RK4 map for `seconds` (by matrix power: the same map)."""
    phi, _ = model.transition(dt)
    s = np.concatenate((state.x, state.dx, state.internal))
    s = np.linalg.matrix_power(phi, int(round(seconds / dt))) @ s
    return s[:2], s[2:4], s[4:]


MASS = spd(0.2, 2.0)
STIFF = spd(50.0, 500.0)
DAMP = spd(1.0, 5.0)


@PROPS
@given(MASS, STIFF, DAMP, force_history())
def test_maxwell_rest_is_C_inverse_times_impulse(M, K, C, history):
    model = MaxwellModel(M, K, C)
    state = run(model, history)
    impulse = sum(f * n * 10e-3 for f, n in history)
    assert np.allclose(state.impulse, impulse, atol=1e-12)
    x, dx, _ = settle(model, state)
    expect = np.linalg.solve(C, impulse)
    assert np.allclose(x, expect, atol=1e-9 + 1e-6 * np.abs(expect).max())
    assert np.allclose(dx, 0.0, atol=1e-9)
    assert np.allclose(model.rest_position(state), expect, atol=1e-12)


@PROPS
@given(MASS, STIFF, DAMP, force_history())
def test_voigt_returns_to_zero(M, K, C, history):
    model = VoigtModel(M, K, C)
    x, dx, _ = settle(model, run(model, history))
    assert np.allclose(x, 0.0, atol=1e-10) and np.allclose(dx, 0.0, atol=1e-10)


@PROPS
@given(MASS, STIFF, DAMP, STIFF, force_history())
def test_zener_rest_and_held_force_equilibrium(M, K, C, K_e, history):
    """The SLS returns to 0 once the force is gone; under a force held long enough it
    rests at K_e^-1 F with the Maxwell arm relaxed (damper position p = x)."""
    model = ZenerModel(M, K, C, K_e)
    x, dx, p = settle(model, run(model, history))
    assert np.allclose(x, 0.0, atol=1e-10) and np.allclose(p, 0.0, atol=1e-10)
    f_last = history[-1][0]
    phi, gamma = model.transition(1e-3)
    n = 600000
    # s_n = Phi^n s_0 + sum_k Phi^k Gamma F: the held-force fixed point (I - Phi)^-1 Gamma F
    s_inf = np.linalg.solve(np.eye(6) - phi, gamma @ f_last)
    s = np.concatenate((x, dx, p))
    s = np.linalg.matrix_power(phi, n) @ (s - s_inf) + s_inf
    expect = np.linalg.solve(K_e, f_last)
    assert np.allclose(s[:2], expect, atol=1e-9) and np.allclose(s[4:], expect, atol=1e-9)


def exact_steps(model, history, h, steps_per_block):
    """Exact states after every step of length h for the piecewise-constant force
    (augmented matrix exponential of ds = A s + B F)."""
    A, B = model.A, model.B
    s, out = np.zeros(6), []
    for f, blocks in history:
        aug = np.zeros((7, 7))
        aug[:6, :6] = A
        aug[:6, 6] = B @ f
        e = expm(aug * h)
        for _ in range(blocks * steps_per_block):
            s = e[:6, :6] @ s + e[:6, 6]
            out.append(s)
    return np.array(out)


@PROPS
@given(MASS, STIFF, DAMP, st.sampled_from(["maxwell", "voigt"]), force_history(3, nonzero=True))
def test_halving_dt_shrinks_the_rk4_error_about_16_times(M, K, C, kind, history):
    """Global RK4 error ~ h^4: from h to h/2 it shrinks by ~16. The step is set from the
    model's fastest pole, |lambda_max| h = 0.2 (the asymptotic regime); the error is the
    largest over every coarse step time (the force switches every 10 coarse steps). The
    largest over many times, not the error at one instant: an underdamped model's error
    oscillates, and at a single instant its leading h^4 term can be near a zero crossing
    (Voigt, M = 0.2, K = 100, C = 5, one block gave 24 at the block boundary alone)."""
    model = (MaxwellModel if kind == "maxwell" else VoigtModel)(M, K, C)
    h = 0.2 / np.abs(np.linalg.eigvals(model.A)).max()
    exact = exact_steps(model, history, h, 10)
    errors = []
    for dt, n_per_block in ((h, 10), (h / 2, 20)):
        s, states = np.zeros(6), []
        for f, blocks in history:
            for _ in range(blocks * n_per_block):
                s = rk4_step(model.derivative, s, f, dt)
                states.append(s)
        states = np.array(states)[n_per_block // 10 - 1 :: n_per_block // 10]
        errors.append(np.abs(states - exact).max())
    n_steps = 20 * sum(b for _, b in history)
    round_off = np.finfo(float).eps * np.abs(exact).max() * n_steps
    assert errors[0] > 100 * round_off  # the ratio is one of truncation errors
    ratio = errors[0] / errors[1]
    assert 12.0 < ratio < 20.0, (errors, ratio)
