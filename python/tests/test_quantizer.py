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
        assert q.index(-math.nextafter(hi, 0)) == -m  # odd symmetry at the upper boundary too
        assert q.index(-hi) == -min(m + 1, R)
        assert q.value(m) == 2 * sigma * m
        assert q.value(-m) == -2 * sigma * m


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


@pytest.mark.parametrize("cls", [qcdos.Quantizer, qcdos.QuantizerF32])
def test_value_range_checks_python_ints(cls):
    q = cls(5, 0.5)
    assert q.value(5) == 5.0 and q.value(-5) == -5.0 and q.value(0) == 0.0
    # A Python int outside [-R, R] used to pass (100 -> 100.0) or escape as RuntimeError (2**40).
    for z in (6, -6, 100, 2**31, 2**40, -(2**40), 2**100):
        with pytest.raises(qcdos.ConfigError) as err:
            q.value(z)
        assert err.value.field == "z"
        assert "[-5, 5]" in str(err.value)
    for z in ([6], np.array([0, -100]), np.array([2**40])):
        with pytest.raises(qcdos.ConfigError) as err:
            q.value(z)
        assert err.value.field == "z" and "[-5, 5]" in str(err.value)
    # The array path refuses non-integer values instead of truncating them.
    for z in ([1.5], np.array([0.0, -2.5]), [True], np.array([True])):
        with pytest.raises(qcdos.ConfigError) as err:
            q.value(z)
        assert err.value.field == "z"
    with pytest.raises(qcdos.ConfigError):
        q.value(True)
    assert np.array_equal(q.value(np.array([[1.0, -2.0], [3, 0]])), [[1.0, -2.0], [3.0, 0.0]])


def test_float32_data_values_saturate_instead_of_ub():
    # chi beyond float's range converts to +-inf: index +-R and the overflow flag.
    q = qcdos.QuantizerF32(5, 0.5)
    for huge in (1e300, 1e39, 3.5e38, 1.7976931348623157e308):
        assert q.index(huge) == 5 and q.index(-huge) == -5
        assert q.saturates(huge) and q.saturates(-huge)
    chi = np.array([1e300, -1e300, 1.0, 3.4e38, -1e39, math.nan])
    assert q.index(chi).tolist() == [5, -5, 1, 5, -5, 5]
    assert q.saturates(chi).tolist() == [True, True, False, True, True, True]
    assert q.index(np.float64(2.0)) == 2  # in-range doubles round as before


@pytest.mark.parametrize("sigma", [1e300, 3.5e38, 1e-39, 1e-300, 5e-324])
def test_float32_sigma_must_be_a_normal_float(sigma):
    with pytest.raises(qcdos.ConfigError) as err:
        qcdos.QuantizerF32(3, sigma)
    assert err.value.field == "sigma"
    if sigma == 5e-324:  # subnormal in double too
        with pytest.raises(qcdos.ConfigError, match="normal"):
            qcdos.Quantizer(3, sigma)
    else:
        assert qcdos.Quantizer(3, sigma if sigma < 1e300 else 1e-3).sigma > 0  # double accepts what it represents


@pytest.mark.parametrize("args, field", [((1e300, 0.5, 2.0), "theta0"), ((1e39, 0.5, 2.0), "theta0"),
                                         ((1e-300, 0.5, 2.0), "theta0"), ((1.0, 1e-300, 2.0), "gamma1"),
                                         ((1.0, 1e-40, 2.0), "gamma1"), ((1.0, 1 - 1e-12, 2.0), "gamma1"),
                                         ((1.0, 0.5, 1e300), "gamma2"), ((1.0, 0.5, 1e-45), "gamma2")])
def test_zoom_parameter_f32_config_must_be_a_normal_float(args, field):
    with pytest.raises(qcdos.ConfigError) as err:
        qcdos.ZoomParameterF32(*args)
    assert err.value.field == field
    z = qcdos.ZoomParameterF32(1.0, 0.85, 1.4)  # the same values in range: accepted, and θ zooms in float32
    z.update(True)
    assert z.theta == np.float32(1.0) * np.float32(0.85)
