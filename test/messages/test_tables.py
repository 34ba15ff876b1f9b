"""Tests of sdp_ros.messages.tables: PointCloud2 tables round trip and validation."""
from __future__ import annotations

from builtin_interfaces.msg import Time
import numpy as np
import pytest
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header

from sdp_ros.messages.tables import SUPPORTED_DTYPES, TableError, decode_table, encode_table


def header() -> Header:
    return Header(stamp=Time(sec=7, nanosec=99), frame_id='zed_left_optical')


def sample_columns(n: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(42)
    return {
        'id': np.arange(n, dtype=np.uint32),
        'x': rng.integers(0, 1280, n).astype(np.int32) - 5,
        'label': rng.integers(0, 255, n).astype(np.uint8),
        'w': rng.integers(0, 60000, n).astype(np.uint16),
        'score': rng.random(n).astype(np.float32),
        'depth_m': rng.random(n) * 10,  # float64
    }


def test_round_trip_all_dtypes() -> None:
    cols = sample_columns(7)
    h = header()
    msg = encode_table(h, cols)
    assert (msg.height, msg.width, msg.is_dense) == (1, 7, True)
    assert msg.header == h and msg.header is not h
    assert [f.name for f in msg.fields] == list(cols)
    assert msg.point_step == 4 + 4 + 1 + 2 + 4 + 8  # packed
    assert msg.row_step == msg.point_step * 7 and len(msg.data) == msg.row_step
    assert {f.datatype for f in msg.fields} == set(SUPPORTED_DTYPES.values())
    out = decode_table(msg)
    assert list(out) == list(cols)
    for name, arr in cols.items():
        assert out[name].dtype == arr.dtype, name
        np.testing.assert_array_equal(out[name], arr, err_msg=name)


def test_zero_rows_round_trip() -> None:
    cols = sample_columns(0)
    msg = encode_table(header(), cols)
    assert msg.width == 0 and msg.height == 1 and len(msg.data) == 0
    out = decode_table(msg)
    assert list(out) == list(cols)
    assert all(out[n].shape == (0,) and out[n].dtype == cols[n].dtype for n in cols)


def test_decoded_columns_are_owned_and_native() -> None:
    msg = encode_table(None, {'v': np.array([1.0, 2.0], np.float32)})
    assert msg.header.frame_id == ''
    out = decode_table(msg)
    out['v'][0] = 99.0  # writable and independent of the message
    np.testing.assert_array_equal(decode_table(msg)['v'], [1.0, 2.0])


def test_big_endian_input_column_and_big_endian_message() -> None:
    msg = encode_table(header(), {'a': np.array([1, 258], dtype='>u2')})
    np.testing.assert_array_equal(decode_table(msg)['a'], [1, 258])
    be = PointCloud2(height=1, width=2, is_bigendian=True, point_step=4, row_step=8,
                     fields=[PointField(name='a', offset=0, datatype=PointField.INT32, count=1)],
                     data=np.array([-3, 70000], dtype='>i4').tobytes(), is_dense=True)
    out = decode_table(be)
    assert out['a'].dtype == np.int32 and out['a'].dtype.isnative
    np.testing.assert_array_equal(out['a'], [-3, 70000])


def test_decode_foreign_layout_with_padding() -> None:
    # A cloud from another producer: xyz float32 + padding + int16 field, point_step 20.
    dtype = np.dtype({'names': ['x', 'y', 'z', 'ring'],
                      'formats': ['<f4', '<f4', '<f4', '<i2'],
                      'offsets': [0, 4, 8, 16], 'itemsize': 20})
    rows = np.zeros(3, dtype=dtype)
    rows['x'] = [1, 2, 3]
    rows['ring'] = [-1, 0, 5]
    fields = [PointField(name=n, offset=o, datatype=d, count=1) for n, o, d in
              [('x', 0, 7), ('y', 4, 7), ('z', 8, 7), ('ring', 16, PointField.INT16)]]
    msg = PointCloud2(height=1, width=3, fields=fields, point_step=20, row_step=60,
                      data=rows.tobytes(), is_dense=True)
    out = decode_table(msg)
    np.testing.assert_array_equal(out['x'], [1, 2, 3])
    np.testing.assert_array_equal(out['ring'], [-1, 0, 5])


@pytest.mark.parametrize('cols, match', [
    ({}, 'at least one column'),
    ({'a': np.zeros(2, np.int64)}, 'unsupported dtype int64'),
    ({'a': np.zeros(2, bool)}, 'unsupported dtype bool'),
    ({'a': np.zeros((2, 2), np.float32)}, '1-D'),
    ({'a': np.zeros(2, np.float32), 'b': np.zeros(3, np.float32)}, "'b' has 3 rows"),
    ({'': np.zeros(2, np.float32)}, 'non-empty strings'),
])
def test_encode_rejects(cols: dict[str, np.ndarray], match: str) -> None:
    with pytest.raises(TableError, match=match):
        encode_table(header(), cols)


def corrupt(**changes: object) -> PointCloud2:
    msg = encode_table(header(), {'a': np.arange(4, dtype=np.uint32),
                                  'b': np.ones(4, np.float32)})
    for key, value in changes.items():
        setattr(msg, key, value)
    return msg


def test_decode_rejects_bad_messages() -> None:
    with pytest.raises(TableError, match='expected 32 bytes of data, got 31'):
        decode_table(corrupt(data=bytes(31)))
    with pytest.raises(TableError, match='does not fit in point_step'):
        decode_table(corrupt(point_step=6, row_step=24))
    with pytest.raises(TableError, match='row_step'):
        decode_table(corrupt(row_step=8))
    with pytest.raises(TableError, match='no fields'):
        decode_table(corrupt(fields=[]))
    f = PointField(name='a', offset=0, datatype=PointField.UINT32, count=1)
    with pytest.raises(TableError, match='duplicate'):
        decode_table(corrupt(fields=[f, PointField(name='a', offset=4, datatype=7, count=1)]))
    with pytest.raises(TableError, match='overlap'):
        decode_table(corrupt(fields=[f, PointField(name='b', offset=2, datatype=7, count=1)]))
    with pytest.raises(TableError, match='unknown datatype'):
        decode_table(corrupt(fields=[PointField(name='a', offset=0, datatype=42, count=1)]))
    with pytest.raises(TableError, match='count 3'):
        decode_table(corrupt(fields=[PointField(name='a', offset=0, datatype=7, count=3)]))
    # Absurd declared size with little data: rejected by arithmetic, no allocation.
    with pytest.raises(TableError, match='bytes of data'):
        decode_table(corrupt(width=10**9, row_step=8 * 10**9))
