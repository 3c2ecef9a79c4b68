"""The agent's parts on their own: decoder/encoder copies and the observer equation."""

import numpy as np
import pytest

import qcdos
from qcdos import _core

A = np.array([[1.1162, 0.1109], [0.2218, 1.1162]])
B = np.array([[0.1052, 0.0053], [0.0, 0.1052]])
C = np.array([[1.0, 2.0]])
F = np.array([[0.2757], [0.2134]])


def test_encoder_and_decoder_copies_stay_identical():
    rng = np.random.default_rng(11)
    q = qcdos.Quantizer(7, 0.5)
    enc, dec = _core.StateEncoder(2), _core.StateDecoder(2)
    theta, x = 1.0, np.zeros(2)
    for k in range(1, 2001):
        x = 0.5 * A @ x + rng.normal(size=2)  # any signal: the copies must agree whatever it is
        overflow = enc.encode(A, x, theta, q)
        z = enc.indices
        chi = (x - A @ dec.value) / theta  # the quantizer input, recomputed in NumPy
        assert np.array_equal(z, q.index(chi))
        assert overflow == bool(q.saturates(chi).any())
        if rng.random() < 0.8:
            step = theta * (2 * 0.5)
            enc.update(A, step)
            dec.update(A, step, z)
            theta *= 0.9
        else:
            enc.predict(A)
            dec.predict(A)
            theta *= 1.2
        assert np.array_equal(enc.value, dec.value)


def test_decoder_update_is_the_paper_equation():
    dec = _core.StateDecoder(2)
    dec.update(A, 0.25, [2, -1])
    np.testing.assert_array_equal(dec.value, [0.5, -0.25])
    dec.predict(A)
    np.testing.assert_allclose(dec.value, A @ [0.5, -0.25], rtol=0, atol=1e-15)
    with pytest.raises(qcdos.ConfigError):
        dec.update(A, 0.25, [1, 2, 3])
    with pytest.raises(qcdos.ConfigError):
        _core.StateEncoder(2).encode(A, [1.0, 0.0], 0.0, qcdos.Quantizer(3, 1.0))


def test_observer_matches_its_equation():
    model = qcdos.AgentModel(A, B, C, 4.2 * np.eye(2), F, gamma1=0.85, gamma2=1.4, theta0=1, sigma=1, R=3,
                             storage="dynamic")
    obs = _core.Observer(model)
    rng = np.random.default_rng(3)
    x = np.array([1.0, -1.0])
    obs.start(C @ x)
    xhat, y_prev = np.zeros(2), C @ x
    for _ in range(50):
        u = rng.normal(size=2)
        x = A @ x + B @ u
        obs.advance(C @ x, u)
        xhat = A @ xhat + B @ u + F @ (y_prev - C @ xhat)
        y_prev = C @ x
        np.testing.assert_allclose(obs.estimate, xhat, rtol=1e-12, atol=1e-12)
    # e_o decays like (A - FC)^k: rho(A - FC) = 0.81
    assert np.linalg.norm(x - obs.estimate) < 1e-3 * np.linalg.norm(x)
    with pytest.raises(qcdos.ConfigError, match=r"u_prev: expected shape \(2, 1\)"):
        obs.advance(C @ x, [1.0])
