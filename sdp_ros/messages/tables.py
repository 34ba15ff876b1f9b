"""Per-frame structured outputs as ``sensor_msgs/PointCloud2`` "tables". No rclpy.

A table is a PointCloud2 with ``height = 1``, ``width = rows``, one named, typed
``PointField`` (``count = 1``) per column, packed rows (``point_step`` = sum of the field sizes),
``is_dense = True``, host byte order, and the header copied from the input frame. Rows are built
with a structured numpy dtype and written as ``bytes``.

Supported column dtypes: uint8, uint16, uint32, int32, float32, float64 (no implicit casting:
other dtypes are rejected so a value is never silently truncated).
"""
from __future__ import annotations

import sys
from typing import Any, Literal

import numpy as np
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header

from sdp_ros.messages.image_io import copy_header

__all__ = ['SUPPORTED_DTYPES', 'TableError', 'decode_table', 'encode_table']


class TableError(ValueError):
    """A table cannot be encoded or decoded (bad columns, fields or sizes)."""


#: numpy dtype -> PointField datatype for the columns this module writes.
SUPPORTED_DTYPES: dict[np.dtype[Any], int] = {
    np.dtype(np.uint8): PointField.UINT8,
    np.dtype(np.uint16): PointField.UINT16,
    np.dtype(np.uint32): PointField.UINT32,
    np.dtype(np.int32): PointField.INT32,
    np.dtype(np.float32): PointField.FLOAT32,
    np.dtype(np.float64): PointField.FLOAT64,
}

# Every PointField datatype, for decoding (tables from other producers may use int8/int16).
_DATATYPE_TO_DTYPE: dict[int, np.dtype[Any]] = {
    PointField.INT8: np.dtype(np.int8),
    PointField.UINT8: np.dtype(np.uint8),
    PointField.INT16: np.dtype(np.int16),
    PointField.UINT16: np.dtype(np.uint16),
    PointField.INT32: np.dtype(np.int32),
    PointField.UINT32: np.dtype(np.uint32),
    PointField.FLOAT32: np.dtype(np.float32),
    PointField.FLOAT64: np.dtype(np.float64),
}

_HOST_BIG_ENDIAN = sys.byteorder == 'big'


def encode_table(header: Header | None, columns: dict[str, np.ndarray]) -> PointCloud2:
    """Encode equally long 1-D columns as a PointCloud2 table.

    Parameters
    ----------
    header : std_msgs.msg.Header or None
        Copied into the message (not restamped).
    columns : dict of str to numpy.ndarray
        Column name -> 1-D array (any byte order) of a dtype in :data:`SUPPORTED_DTYPES`.
        Order is preserved. Zero rows are allowed; at least one column is required.

    Returns
    -------
    sensor_msgs.msg.PointCloud2

    Raises
    ------
    TableError
        No columns, empty / duplicate names, non-1-D arrays, unequal lengths, unsupported dtype.
    """
    if not columns:
        raise TableError('a table needs at least one column')
    names: list[str] = []
    arrays: list[np.ndarray] = []
    length: int | None = None
    for name, values in columns.items():
        if not isinstance(name, str) or not name:
            raise TableError(f'column names must be non-empty strings, got {name!r}')
        arr = np.asarray(values)
        if arr.ndim != 1:
            raise TableError(f'column {name!r} must be 1-D, got shape {arr.shape}')
        native = arr.dtype.newbyteorder('=')
        if native not in SUPPORTED_DTYPES:
            raise TableError(
                f'column {name!r} has unsupported dtype {arr.dtype} (supported: '
                f'{", ".join(str(d) for d in SUPPORTED_DTYPES)})')
        if length is None:
            length = arr.shape[0]
        elif arr.shape[0] != length:
            raise TableError(
                f'column {name!r} has {arr.shape[0]} rows, expected {length} like the others')
        names.append(name)
        arrays.append(arr.astype(native, copy=False))
    assert length is not None
    dtype = np.dtype({'names': names, 'formats': [a.dtype for a in arrays]})  # packed
    rows = np.empty(length, dtype=dtype)
    for name, arr in zip(names, arrays, strict=True):
        rows[name] = arr
    field_info = dtype.fields
    assert field_info is not None
    fields = [
        PointField(name=name, offset=int(field_info[name][1]),
                   datatype=SUPPORTED_DTYPES[arr.dtype], count=1)
        for name, arr in zip(names, arrays, strict=True)
    ]
    return PointCloud2(header=copy_header(header), height=1, width=int(length), fields=fields,
                       is_bigendian=_HOST_BIG_ENDIAN, point_step=int(dtype.itemsize),
                       row_step=int(dtype.itemsize) * int(length), data=rows.tobytes(),
                       is_dense=True)


def decode_table(msg: PointCloud2) -> dict[str, np.ndarray]:
    """Decode a PointCloud2 table into ``{name: 1-D array}`` (owned, native byte order).

    Accepts any PointCloud2 whose fields are scalar (``count == 1``) and fit in ``point_step``;
    an organised cloud (``height > 1``) is flattened row-major.

    Raises
    ------
    TableError
        Duplicate / empty field names, unknown datatype, ``count != 1``, a field outside
        ``point_step``, overlapping fields, ``row_step`` or data length inconsistent with
        ``width * point_step * height``.
    """
    height, width = int(msg.height), int(msg.width)
    point_step, row_step = int(msg.point_step), int(msg.row_step)
    if height < 0 or width < 0 or point_step < 0 or row_step < 0:
        raise TableError('table: negative size')
    if not msg.fields:
        raise TableError('table has no fields')
    order: Literal['>', '<'] = '>' if msg.is_bigendian else '<'
    names: list[str] = []
    formats: list[np.dtype[Any]] = []
    offsets: list[int] = []
    spans: list[tuple[int, int, str]] = []
    for field in msg.fields:
        name = str(field.name)
        if not name or name in names:
            raise TableError(f'table: empty or duplicate field name {name!r}')
        base = _DATATYPE_TO_DTYPE.get(int(field.datatype))
        if base is None:
            raise TableError(f'table: field {name!r} has unknown datatype {field.datatype}')
        if int(field.count) != 1:
            raise TableError(f'table: field {name!r} has count {field.count}, expected 1')
        offset = int(field.offset)
        if offset < 0 or offset + base.itemsize > point_step:
            raise TableError(
                f'table: field {name!r} ({base}, offset {offset}) does not fit in point_step '
                f'{point_step}')
        names.append(name)
        formats.append(base.newbyteorder(order) if base.itemsize > 1 else base)
        offsets.append(offset)
        spans.append((offset, offset + base.itemsize, name))
    spans.sort()
    for (_, end_a, name_a), (start_b, _, name_b) in zip(spans, spans[1:], strict=False):
        if start_b < end_a:
            raise TableError(f'table: fields {name_a!r} and {name_b!r} overlap')
    rows = height * width
    if height > 0 and width > 0 and row_step < width * point_step:
        raise TableError(
            f'table: row_step {row_step} < width {width} * point_step {point_step}')
    needed = row_step * height
    data = msg.data
    buf = data if isinstance(data, np.ndarray) else np.frombuffer(data, dtype=np.uint8)
    if buf.size < needed:
        raise TableError(f'table: expected {needed} bytes of data, got {buf.size}')
    dtype = np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                      'itemsize': point_step})
    out: dict[str, np.ndarray] = {}
    if rows == 0:
        for name, fmt in zip(names, formats, strict=True):
            out[name] = np.zeros(0, dtype=fmt.newbyteorder('='))
        return out
    view = np.ndarray(shape=(height, width), dtype=dtype, buffer=buf.reshape(-1),
                      strides=(row_step, point_step))
    for name, fmt in zip(names, formats, strict=True):
        out[name] = np.array(view[name].reshape(-1), dtype=fmt.newbyteorder('='))
    return out
