"""Packet format version 2: round trips in both profiles (normal and refresh packets), the documented
sizes, every named mismatch and every rejection path."""

import math

import numpy as np
import pytest

import qcdos


def _refresh_crc(buf: bytearray) -> bytes:
    crc = qcdos._core.crc16(bytes(buf[:-2]))
    buf[-2], buf[-1] = crc >> 8, crc & 0xFF
    return bytes(buf)


def test_crc_check_value():
    assert qcdos._core.crc16(b"123456789") == 0x29B1


@pytest.mark.parametrize("profile", ["full", "compact"])
@pytest.mark.parametrize("R", [1, 2, 3, 5, 19, 127, 128, 1000, 32767, 65535])
def test_round_trip(R, profile):
    rng = np.random.default_rng(R)
    compact = profile == "compact"
    if compact and R > 32767:
        pytest.skip("the compact profile's indices have at most 16 bits")
    head = 5 if compact else 15
    for n in (1, 2, 4, 7, 16):
        z = rng.integers(-R, R + 1, size=n).astype(np.int32)
        z[0] = R
        if n > 1:
            z[1] = -R
        sender, step, field = (255, 2**32 - 1, 15) if compact else (65535, 2**32 - 1, 255)
        data = qcdos.encode_packet(sender, step, z, R, profile=profile, config_id=field if not compact else 15,
                                   epoch=field, last_success_age=field - 1, request=True)
        bits = int(np.ceil(np.log2(2 * R + 1)))
        assert len(data) == head + (n * bits + 7) // 8 + 2 == qcdos.packet_size(n, R, profile=profile)
        p = qcdos.decode_packet(data, n, R, profile=profile, config_id=field if not compact else 15)
        assert (p.sender, p.step) == (sender, 255 if compact else step)  # compact: k mod 256
        assert (p.epoch, p.last_success_age, p.request, p.refresh) == (field, field - 1, True, None)
        assert np.array_equal(p.indices, z)


@pytest.mark.parametrize("profile", ["full", "compact"])
@pytest.mark.parametrize("scalar", ["float64", "float32"])
def test_refresh_round_trip(profile, scalar):
    x = np.array([0.1, -3.25e7, 1.5e-30])
    data = qcdos.encode_packet(4, 300, [1, 0, -1], 2, profile=profile, refresh=(x, 0.625, True, scalar))
    assert len(data) == qcdos.packet_size(3, 2, profile=profile, refresh=True, scalar=scalar)
    p = qcdos.decode_packet(data, 3, 2, profile=profile, scalar=scalar)
    xt, theta, guard = p.refresh
    assert xt.dtype == np.dtype(scalar) and np.array_equal(xt, x.astype(scalar)) and theta == 0.625 and guard
    other = "float32" if scalar == "float64" else "float64"
    with pytest.raises(qcdos.PacketError) as err:
        qcdos.decode_packet(data, 3, 2, profile=profile, scalar=other)
    assert err.value.status == "packet_scalar_mismatch"


def test_documented_sizes():
    """docs/recovery.md, "Message sizes": the paper's general example, n = 2, R = 5."""
    assert qcdos.packet_size(2, 5) == 18
    assert qcdos.packet_size(2, 5, profile="compact") == 8
    assert qcdos.packet_size(2, 5, refresh=True, scalar="float32") == 32
    assert qcdos.packet_size(2, 5, profile="compact", refresh=True, scalar="float32") == 22
    assert qcdos.packet_size(2, 5, refresh=True) == 44
    assert qcdos.packet_size(2, 5, profile="compact", refresh=True) == 34


def test_issue_snippet_refuses_another_configuration():
    p = qcdos.encode_packet(3, 17, [1, -5], R=5)
    assert np.array_equal(qcdos.decode_packet(p, 2, 5).indices, [1, -5])
    for args, status in [((2, 6), "packet_range_mismatch"), ((1, 5), "packet_state_size_mismatch")]:
        with pytest.raises(qcdos.PacketError) as err:
            qcdos.decode_packet(p, *args)
        assert err.value.status == status and status in str(err.value)
    with pytest.raises(qcdos.PacketError) as err:
        qcdos.decode_packet(p, 2, 5, config_id=1)
    assert err.value.status == "packet_config_mismatch"
    with pytest.raises(qcdos.PacketError) as err:
        qcdos.decode_packet(p, 2, 5, profile="compact")
    assert err.value.status == "packet_profile_mismatch"
    c = qcdos.encode_packet(3, 17, [1, -5], R=5, profile="compact", config_id=4)
    assert len(c) == 8
    for kw, status in [(dict(config_id=3), "packet_config_mismatch"), (dict(R=9), "packet_range_mismatch"),
                       (dict(n=3), "packet_state_size_mismatch"), (dict(profile="full"), "packet_profile_mismatch")]:
        args = dict(n=2, R=5, profile="compact", config_id=4)
        args.update(kw)
        if args["profile"] == "full":
            args["config_id"] = 4
        with pytest.raises(qcdos.PacketError) as err:
            qcdos.decode_packet(c, **args)
        assert err.value.status == status


def test_rejections_name_the_check():
    data = qcdos.encode_packet(3, 17, [1, -5], 5)
    longer = bytearray(data + b"\0")
    cases = {
        "packet_wrong_length": _refresh_crc(longer),
        "packet_bad_crc": data[:4] + bytes([data[4] ^ 0x10]) + data[5:],
    }
    buf = bytearray(data)
    buf[0] = 1  # format version 1
    cases["packet_unknown_version"] = _refresh_crc(buf)
    buf = bytearray(data)
    buf[15] = 0xFF  # first 4-bit code 15 -> z = 10 > R = 5
    cases["packet_index_out_of_range"] = _refresh_crc(buf)
    for status, bad in cases.items():
        with pytest.raises(qcdos.PacketError) as err:
            qcdos.decode_packet(bad, 2, 5)
        assert err.value.status == status
        assert status in str(err.value)
    # Padding: R = 2 -> 3 bits, 2 indices = 6 bits; set a padding bit.
    buf = bytearray(qcdos.encode_packet(1, 1, [2, -2], 2))
    buf[15] |= 0x80
    with pytest.raises(qcdos.PacketError) as err:
        qcdos.decode_packet(_refresh_crc(buf), 2, 2)
    assert err.value.status == "packet_bad_padding"
    # A refresh body with a guard byte other than 0/1.
    buf = bytearray(qcdos.encode_packet(1, 1, [2, -2], 2, refresh=(np.zeros(2), 1.0, False, "float64")))
    buf[-3] = 2
    with pytest.raises(qcdos.PacketError) as err:
        qcdos.decode_packet(_refresh_crc(buf), 2, 2)
    assert err.value.status == "packet_bad_refresh"
    # A PacketError is a ValueError.
    with pytest.raises(ValueError):
        qcdos.decode_packet(b"", 2, 5)


def test_encode_refusals():
    with pytest.raises(qcdos.PacketError) as err:
        qcdos.encode_packet(1, 1, [6], 5)
    assert err.value.status == "packet_index_out_of_range"
    for kwargs, field in [(dict(sender=-1), "sender"), (dict(sender=70000), "sender"), (dict(step=-1), "step"),
                          (dict(epoch=256), "epoch"), (dict(last_success_age=-1), "last_success_age"),
                          (dict(R=0), "R"), (dict(R=65536), "R"), (dict(config_id=65536), "config_id"),
                          (dict(profile="compact", sender=256), "sender"),
                          (dict(profile="compact", config_id=16), "config_id"),
                          (dict(profile="compact", epoch=16), "epoch"), (dict(profile="compact", R=32768), "R"),
                          (dict(profile="tiny"), "profile"), (dict(request=1), "request"),
                          (dict(refresh=(np.zeros(1), 1.0, False, "float16")), "scalar"),
                          (dict(refresh=(np.zeros(2), 1.0, False, "float64")), "refresh"),
                          (dict(refresh=(np.zeros(1), 0.0, False, "float64")), "refresh"),
                          (dict(refresh=(np.zeros(1), 1.0, 1, "float64")), "refresh"),
                          (dict(refresh=[0.0]), "refresh")]:
        args = dict(sender=1, step=1, indices=[0], R=5)
        args.update(kwargs)
        with pytest.raises(qcdos.ConfigError) as e:
            qcdos.encode_packet(**args)
        assert e.value.field == field, kwargs
    with pytest.raises(qcdos.ConfigError):
        qcdos.encode_packet(1, 1, [[1, 2]], 5)
    with pytest.raises(qcdos.ConfigError) as e:
        qcdos.encode_packet(1, 1, list(range(17)), 20, profile="compact")
    assert e.value.field == "indices"


def test_encode_refuses_non_integer_indices():
    # Non-integer values used to be truncated silently (1.7 -> 1) by a forcecast.
    for bad in ([1.7], [0.5, 1], np.array([-2.25]), [math.nan], [math.inf], [True], np.array([False, True]),
                ["1"], [2**70], [1 + 2j]):
        with pytest.raises(qcdos.ConfigError) as err:
            qcdos.encode_packet(1, 1, bad, 5)
        assert err.value.field == "indices", bad
    # Integer dtypes and exactly integral floats are accepted, with the same bytes.
    ref = qcdos.encode_packet(1, 1, np.array([3, -5], dtype=np.int32), 5)
    for ok in ([3, -5], np.array([3, -5], dtype=np.int8), np.array([3.0, -5.0]), np.array([3, -5], dtype=np.int64),
               np.array([3, -5], dtype=np.float32)):
        assert qcdos.encode_packet(1, 1, ok, 5) == ref
    assert qcdos.encode_packet(1, 1, np.array([3, 5], dtype=np.uint16), 5) == qcdos.encode_packet(1, 1, [3, 5], 5)
    # Integral but out of range stays a PacketError (unsigned beyond int64 is a ConfigError).
    for big in ([6.0], [2**40], np.array([-6], dtype=np.int16)):
        with pytest.raises(qcdos.PacketError) as perr:
            qcdos.encode_packet(1, 1, big, 5)
        assert perr.value.status == "packet_index_out_of_range"
    with pytest.raises(qcdos.ConfigError):
        qcdos.encode_packet(1, 1, np.array([2**64 - 1], dtype=np.uint64), 5)
