import numpy as np
import pytest

from sim.physics.finger import Q_INITIAL, FingerParameters, finger_model


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


@pytest.fixture
def finger():
    return finger_model(FingerParameters())


@pytest.fixture
def q_initial():
    return Q_INITIAL.copy()
