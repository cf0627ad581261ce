"""The soft arm's recurrent forward model: one GRU over the motor history, its NumPy forward pass,
its artifact, a seeded training and what it learns from one iteration's babbling."""

import re
import time

import numpy as np
import pytest
import torch

from gaitctl.core.extras import MissingExtra
from gaitctl.systems.soft_arm import cpg, forward_model, rnn_model, tasks
from gaitctl.systems.soft_arm.robot import SoftArm, SoftArmConfig

D = cpg.J * cpg.K * 6


def _random_data(n=96, seed=0):
    rng = np.random.default_rng(seed)
    return forward_model.Dataset(rng.uniform(0, 90, (n, D)), rng.normal(0, 20, (n, 4)), np.arange(n) % cpg.K)


def _babbling(beta, seed):
    """One iteration's recording of the simulator (3 + 2 cycles of beta, 80 babbling), embedded."""
    robot = SoftArm(SoftArmConfig(), space=None)
    robot.connect()
    made = robot.execute(tasks.params_from_gait(beta), np.random.default_rng(seed)).artifacts
    return forward_model.dataset(made["gaits"], made["commands"], made["tips"])


@pytest.fixture(scope="module")
def small_model():
    return rnn_model.train(_random_data(), hidden=8, epochs=2, seed=1)[0]


def test_one_network_predicts_every_phase_of_windows_and_of_repeated_gaits(small_model):
    windows = np.random.default_rng(2).uniform(0, 90, (5, cpg.K, D))
    predicted = small_model.predict(windows)
    assert predicted.shape == (5, cpg.K, 4)
    assert np.allclose(predicted[3, 6], small_model.predict_windows(windows[3, 6][None])[0], rtol=0, atol=1e-12)
    gaits = np.random.default_rng(3).uniform(0, 90, (7, 6, cpg.K))
    expected = small_model.predict_gaits(gaits)
    assert expected.shape == (7, cpg.K, 4)
    assert np.array_equal(expected, small_model.predict(cpg.repeated_windows(gaits)))
    # no phase input: the same history gives the same tip whichever phase's slot it sits in
    assert np.allclose(small_model.predict(np.repeat(windows[:, :1], cpg.K, axis=1)), predicted[:, :1], atol=1e-12)


def test_the_numpy_forward_pass_equals_torch_s_gru_and_read_out():
    torch.manual_seed(4)
    gru = torch.nn.GRU(6, 12, batch_first=True, dtype=torch.float64)
    out = torch.nn.Linear(12, 4, dtype=torch.float64)
    with torch.no_grad():
        for p in (*gru.parameters(), *out.parameters()):
            p.mul_(3.0)  # gates driven well into saturation as well as through the middle
    weights = [p.detach().numpy() for p in (gru.weight_ih_l0, gru.weight_hh_l0, gru.bias_ih_l0, gru.bias_hh_l0,
                                            out.weight, out.bias)]
    mean, scale = np.array([1.0, -2.0, 3.0, 4.0]), np.array([10.0, 20.0, 5.0, 2.0])
    model = rnn_model.RecurrentModel(*weights, mean, scale)
    windows = np.random.default_rng(5).uniform(0, 90, (40, D))
    with torch.no_grad():
        sequences = torch.from_numpy(forward_model.scaled(windows).reshape(40, -1, 6))
        theirs = out(gru(sequences)[1][0]).numpy() * scale + mean
    assert np.abs(model.predict_windows(windows) - theirs).max() < 1e-10


def test_the_arrays_round_trip_exactly_through_an_npz_and_name_their_kind(small_model, tmp_path):
    arrays = small_model.to_arrays()
    assert str(arrays["kind"]) == "rnn" and int(arrays["hidden"]) == 8
    np.savez(tmp_path / "model.npz", **arrays)
    with np.load(tmp_path / "model.npz") as stored:  # no pickle: the kind is a plain string array
        again = rnn_model.RecurrentModel.from_arrays(dict(stored))
    gaits = np.random.default_rng(6).uniform(0, 90, (4, 6, cpg.K))
    assert np.array_equal(again.predict_gaits(gaits), small_model.predict_gaits(gaits))
    phase_models = forward_model.train(_random_data(), hidden=4, epochs=2)[0]
    with pytest.raises(ValueError, match="of kind 'mlp'"):
        rnn_model.RecurrentModel.from_arrays(phase_models.to_arrays())
    with pytest.raises(ValueError, match="hidden = 9 but hold a GRU of 8 units"):
        rnn_model.RecurrentModel.from_arrays({**arrays, "hidden": np.array(9)})


def test_one_seed_trains_identical_weights_and_the_thread_count_is_restored():
    before = torch.get_num_threads()
    first, loss = rnn_model.train(_random_data(), hidden=8, epochs=3, seed=7)
    second, again = rnn_model.train(_random_data(), hidden=8, epochs=3, seed=7)
    other = rnn_model.train(_random_data(), hidden=8, epochs=3, seed=8)[0]
    assert loss == again
    assert all(np.array_equal(first.to_arrays()[k], second.to_arrays()[k]) for k in first.to_arrays())
    assert not np.array_equal(first.w_hh, other.w_hh)
    assert torch.get_num_threads() == before


def test_trained_on_one_iteration_s_babbling_it_predicts_held_out_babbling_far_better_than_the_means():
    beta = np.clip(45 + np.random.default_rng(8).normal(0, 15, (6, cpg.K)), 0, 90)
    seen, held_out = _babbling(beta, 1), _babbling(beta, 2)
    assert 600 <= len(seen.phases) <= 700  # one iteration: 80 babbling cycles
    start = time.process_time()  # CPU time: torch runs on one thread, and a busy machine does not stretch it
    model, loss = rnn_model.train(seen)
    seconds = time.process_time() - start
    error = forward_model.estimation_error(model, held_out)
    spread = np.mean(np.sum((held_out.tips - seen.tips.mean(0)) ** 2, axis=1))  # the model that predicts the mean
    phase_means = np.stack([seen.of_phase(k)[1].mean(0) for k in range(cpg.K)])
    by_phase = np.mean(np.sum((held_out.tips - phase_means[held_out.phases]) ** 2, axis=1))
    print(f"rnn: {seconds:.1f} s CPU to train on {len(seen.phases)} triplets, held-out {error:.1f} mm^2 "
          f"(the mean {spread:.0f}, each phase's mean {by_phase:.0f}), training loss {loss:.4f}")
    # measured 71 mm^2: 0.016 of the mean's error, 0.04 of each phase's mean's: the history carries the phase
    assert error < 0.1 * spread and error < 0.2 * by_phase
    assert seconds < 30  # one iteration's training (target 20 s on a quiet machine)


def test_training_without_torch_names_the_extra_and_a_trained_model_predicts_without_it(small_model, monkeypatch):
    monkeypatch.setattr("gaitctl.core.extras.installed", lambda module: module != "torch")
    with pytest.raises(MissingExtra, match=re.escape("training needs PyTorch: pip install 'gaitctl[rnn]'")):
        rnn_model.train(_random_data(), hidden=4, epochs=1)
    assert small_model.predict_gaits(np.full((1, 6, cpg.K), 30.0)).shape == (1, cpg.K, 4)
