import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from delta_pin import DeltaModel, DeltaParameters  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="session")
def params():
    return DeltaParameters()


@pytest.fixture(scope="session")
def distributed(params):
    return DeltaModel.from_parameters(params, "distributed")


@pytest.fixture(scope="session")
def lumped(params):
    return DeltaModel.from_parameters(params, "lumped")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def sample_states(distributed):
    from delta_pin.robot.model_check import random_states

    return random_states(distributed.geometry, 25, np.random.default_rng(7))
