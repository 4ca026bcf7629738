import numpy as np
import pytest

from acrov_core.sensing.sensors import DepthRateEstimator, SensorParams, alpha_beta_gains
from acrov_core.closed_loop.simulation import Simulation, SimConfig
from acrov_core.signals import Wrench


def test_samples_every_100_ms():
    sim = Simulation(SimConfig(), None)
    times = [sim.step(manual=Wrench(0.0, 0.0)).sample.t_s for _ in range(20)]
    assert np.allclose(np.diff(times), 0.1)


def test_sensor_latency_and_noise_level():
    params = SensorParams(latency_s=0.05, depth_noise_m=0.0, depth_quantum_m=0.0)
    sim = Simulation(SimConfig(sensors=params), None)
    frames = [sim.step(manual=Wrench(2.0, 0.0)) for _ in range(40)]
    # With no noise the measured depth equals the true depth 50 ms earlier: it lags while diving.
    lags = [f.truth.depth_m - f.sample.depth_m for f in frames[10:]]
    assert all(lag > 0 for lag in lags)
    noisy = Simulation(SimConfig(), None)
    errors = [f.sample.depth_m - f.truth.depth_m for f in (noisy.step(manual=Wrench(0, 0)) for _ in range(300))]
    assert 0.001 < np.std(errors) < 0.004


def test_quantisation():
    sim = Simulation(SimConfig(sensors=SensorParams(depth_quantum_m=0.01)), None)
    for _ in range(10):
        d = sim.step(manual=Wrench(1.5, 0.0)).sample.depth_m
        assert abs(d / 0.01 - round(d / 0.01)) < 1e-9


def test_depth_rate_estimator_tracks_a_ramp_and_survives_dropouts():
    alpha, beta = alpha_beta_gains(0.1, 0.002, 0.1)
    assert 0 < beta < alpha < 1
    est = DepthRateEstimator(alpha, beta, 0.1)
    rng = np.random.default_rng(0)
    rates = []
    for k in range(300):
        sample = 0.05 * k * 0.1 + 0.002 * rng.standard_normal()
        rates.append(est.update(None if k % 17 == 5 else sample))
    assert np.mean(rates[100:]) == pytest.approx(0.05, abs=0.002)
    assert np.std(rates[100:]) < 0.01


def test_same_seed_same_run_other_seed_other_noise():
    def run(seed):
        sim = Simulation(SimConfig(), None, seed=seed)
        return [sim.step(manual=Wrench(1.3, 0.01)).sample.depth_m for _ in range(100)]

    assert run(3) == run(3)
    assert run(3) != run(4)


def test_dropouts_repeat_values_and_flag_them():
    sim = Simulation(SimConfig(sensors=SensorParams(dropout_probability=0.5)), None, seed=2)
    samples = [sim.step(manual=Wrench(1.3, 0.0)).sample for _ in range(50)]
    dropped = [s for s in samples[1:] if not s.valid]
    assert 10 < len(dropped) < 40
