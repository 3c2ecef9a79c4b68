"""The compiled quantizer against the paper's definition (eq. (quantizer))."""

import math

import numpy as np
import pytest

import qcdos


@pytest.mark.parametrize("R, sigma", [(1, 1.0), (5, 0.5), (19, 0.1), (1000, 3e-3)])
def test_interval_boundaries(R, sigma):
    q = qcdos.Quantizer(R, sigma)
    assert q.levels == 2 * R + 1
    assert q.bits == math.ceil(math.log2(2 * R + 1))
    assert q.range == (2 * R + 1) * sigma
    assert q.index(0.0) == 0
    assert q.index(-0.0) == 0
    assert q.index(math.nextafter(sigma, 0)) == 0
    assert q.index(-math.nextafter(sigma, 0)) == 0
    for m in sorted({1, 2, R // 2 + 1, R}):
        if m > R:
            continue
        lo = (2 * m - 1) * sigma  # (2m-1)σ belongs to index m ...
        hi = (2 * m + 1) * sigma  # ... (2m+1)σ to index m+1 (or saturates at R)
        assert q.index(lo) == m and q.index(-lo) == -m
        assert q.index(math.nextafter(lo, 0)) == m - 1
        assert q.index(-math.nextafter(lo, 0)) == -(m - 1)
        assert q.index(math.nextafter(hi, 0)) == m
        assert q.index(hi) == min(m + 1, R)
        assert q.value(m) == 2 * sigma * m


def test_saturation_and_overflow_flag():
    q = qcdos.Quantizer(5, 0.5)
    top = 11 * 0.5
    assert q.index(top) == 5 and not q.saturates(top)  # |χ| = (2R+1)σ is unsaturated
    assert q.index(math.nextafter(top, 1e9)) == 5 and q.saturates(math.nextafter(top, 1e9))
    assert q.index(-math.nextafter(top, 1e9)) == -5 and q.saturates(-math.nextafter(top, 1e9))
    for huge in (1e300, 1.7976931348623157e308):
        assert q.index(huge) == 5 and q.index(-huge) == -5 and q.saturates(huge)
    assert q.index(math.inf) == 5 and q.index(-math.inf) == -5
    assert q.saturates(math.inf) and q.saturates(-math.inf)
    assert q.index(math.nan) == 5 and q.saturates(math.nan)
    assert q.index(-math.nan) == -5
    assert not q.saturates(0.0)


def test_array_matches_scalar_and_odd_symmetry():
    rng = np.random.default_rng(7)
    q = qcdos.Quantizer(19, 0.1)
    chi = rng.uniform(-5, 5, size=(50, 3))
    z = q.index(chi)
    assert z.dtype == np.int32 and z.shape == chi.shape
    assert np.array_equal(z, [[q.index(float(c)) for c in row] for row in chi])
    assert np.array_equal(q.index(-chi), -z)
    # Quantization error bound |χ − q(χ)| ≤ σ when unsaturated (eq. (quantizer error)).
    inside = np.abs(chi) <= q.range
    assert np.all(np.abs(chi - q.value(z))[inside] <= 0.1 + 1e-15)
    assert np.array_equal(q.saturates(chi), np.abs(chi) > q.range)


def test_float32_quantizer_boundaries():
    q = qcdos.QuantizerF32(3, 0.1)
    s = np.float32(0.1)
    for m in (1, 2, 3):
        lo = np.float32(2 * m - 1) * s
        assert q.index(np.array([lo], dtype=np.float32))[0] == m
        below = np.nextafter(lo, np.float32(0))
        assert q.index(np.array([below], dtype=np.float32))[0] == m - 1


@pytest.mark.parametrize("R, sigma, field", [(0, 1.0, "R"), (-3, 1.0, "R"), (2.5, 1.0, "R"), (True, 1.0, "R"),
                                             (3, 0.0, "sigma"), (3, -1.0, "sigma"), (3, math.nan, "sigma"),
                                             (1 << 24, 1.0, "R")])
def test_bad_parameters(R, sigma, field):
    with pytest.raises(qcdos.ConfigError) as err:
        qcdos.Quantizer(R, sigma)
    assert err.value.field == field


def test_zoom_parameter_guards_float32():
    z = qcdos.ZoomParameterF32(1.0, 0.5, 2.0)
    guards = [z.update(True) for _ in range(200)]
    assert any(guards) and z.guard_engaged
    assert z.theta == qcdos.ZoomParameterF32.min_theta > 0
    assert np.isfinite(np.float32(1.0) / np.float32(z.theta))
    z.reset()
    for _ in range(200):
        z.update(False)
    assert z.theta == qcdos.ZoomParameterF32.max_theta and math.isfinite(z.theta)
    with pytest.raises(qcdos.ConfigError):
        qcdos.ZoomParameter(1.0, 1.0, 2.0)
