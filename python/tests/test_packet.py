"""Packet wire format: round trips for R = 1 .. 2^20 and every rejection path."""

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


@pytest.mark.parametrize("R", [1, 2, 3, 5, 19, 127, 128, 1000, 65535, 65536, 2**20 - 1, 2**20])
def test_round_trip(R):
    rng = np.random.default_rng(R)
    for n in (1, 2, 4, 7):
        z = rng.integers(-R, R + 1, size=n).astype(np.int32)
        z[0] = R
        if n > 1:
            z[1] = -R
        data = qcdos.encode_packet(65535, 2**32 - 1, z, R, sync=255)
        bits = int(np.ceil(np.log2(2 * R + 1)))
        assert len(data) == 8 + (n * bits + 7) // 8 + 2 == qcdos.packet_size(n, R)
        p = qcdos.decode_packet(data, n, R)
        assert (p.sender, p.step, p.sync) == (65535, 2**32 - 1, 255)
        assert np.array_equal(p.indices, z)


def test_rejections_name_the_check():
    data = qcdos.encode_packet(3, 17, [1, -5], 5, sync=9)
    cases = {
        "packet_wrong_length": data[:-1],
        "packet_bad_crc": data[:4] + bytes([data[4] ^ 0x10]) + data[5:],
    }
    buf = bytearray(data)
    buf[0] = 7
    cases["packet_unknown_version"] = _refresh_crc(buf)
    buf = bytearray(data)
    buf[8] = 0xFF  # first 4-bit code 15 -> z = 10 > R = 5
    cases["packet_index_out_of_range"] = _refresh_crc(buf)
    for status, bad in cases.items():
        with pytest.raises(qcdos.PacketError) as err:
            qcdos.decode_packet(bad, 2, 5)
        assert err.value.status == status
        assert status in str(err.value)
    # Padding: R = 2 -> 3 bits, 2 indices = 6 bits; set a padding bit.
    buf = bytearray(qcdos.encode_packet(1, 1, [2, -2], 2))
    buf[8] |= 0x80
    with pytest.raises(qcdos.PacketError) as err:
        qcdos.decode_packet(_refresh_crc(buf), 2, 2)
    assert err.value.status == "packet_bad_padding"
    # A PacketError is a ValueError.
    with pytest.raises(ValueError):
        qcdos.decode_packet(b"", 2, 5)


def test_encode_refusals():
    with pytest.raises(qcdos.PacketError) as err:
        qcdos.encode_packet(1, 1, [6], 5)
    assert err.value.status == "packet_index_out_of_range"
    for kwargs, field in [(dict(sender=-1), "sender"), (dict(sender=70000), "sender"), (dict(step=-1), "step"),
                          (dict(sync=256), "sync"), (dict(R=0), "R")]:
        args = dict(sender=1, step=1, indices=[0], R=5, sync=0)
        args.update(kwargs)
        with pytest.raises(qcdos.ConfigError) as e:
            qcdos.encode_packet(**args)
        assert e.value.field == field
    with pytest.raises(qcdos.ConfigError):
        qcdos.encode_packet(1, 1, [[1, 2]], 5)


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
