"""
Blocks of samples as sensor_msgs/PointCloud2: a stamped, self-describing binary table.

One row per sample, `height` 1, `width` n, one FLOAT64 field per column, little endian,
packed without padding. A subscriber decodes a block with one `numpy.frombuffer` call
(`decode_block`), and reads columns by name: `block['ay']`.
"""

from typing import Sequence

from builtin_interfaces.msg import Time
import numpy as np
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header

FLOAT64_SIZE = 8
NS_PER_S = 1_000_000_000
VIBRATION_FIELDS = ('t', 'x', 'y', 'vx', 'vy', 'ax', 'ay')
VIBRATION_UNITS = ('s', 'm', 'm', 'm/s', 'm/s', 'm/s^2', 'm/s^2')


def force_fields(n_rollers: int) -> tuple:
    """Return the contact_forces field names: t, cage_angle, q_1 .. q_<Nb>."""
    return ('t', 'cage_angle') + tuple(f'q_{j}' for j in range(1, n_rollers + 1))


def force_units(n_rollers: int) -> tuple:
    """Return the units of the contact_forces fields (s, rad, then N for each roller)."""
    return ('s', 'rad') + ('N',) * n_rollers


def stamp_from_ns(ns: int) -> Time:
    """Return a builtin_interfaces/Time for an integer count of nanoseconds (>= 0)."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def ns_from_stamp(stamp: Time) -> int:
    """Return the integer nanoseconds of a builtin_interfaces/Time."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def point_fields(names: Sequence[str]) -> list:
    """Return PointField descriptions of packed FLOAT64 columns named `names`."""
    return [PointField(name=name, offset=FLOAT64_SIZE * i, datatype=PointField.FLOAT64,
                       count=1) for i, name in enumerate(names)]


class BlockEncoder:
    """Encode (n, C) float64 tables as PointCloud2 messages with fixed column names."""

    def __init__(self, names: Sequence[str], frame_id: str):
        """Prepare the field list of columns `names` once; `frame_id` goes in every header."""
        if len(set(names)) != len(names) or not names:
            raise ValueError(f'field names {list(names)} are invalid: must be unique, non-empty')
        self.names = tuple(names)
        self.frame_id = frame_id
        self._fields = point_fields(self.names)
        self._point_step = FLOAT64_SIZE * len(self.names)

    def encode(self, table: np.ndarray, stamp_ns: int) -> PointCloud2:
        """Return a PointCloud2 holding `table` (n, C), stamped `stamp_ns` (int ns)."""
        if table.ndim != 2 or table.shape[1] != len(self.names):
            raise ValueError(f'table of shape {table.shape} is invalid: must be '
                             f'(n, {len(self.names)})')
        data = np.ascontiguousarray(table, dtype='<f8').tobytes()
        n = table.shape[0]
        return PointCloud2(
            header=Header(stamp=stamp_from_ns(stamp_ns), frame_id=self.frame_id),
            height=1, width=n, fields=self._fields, is_bigendian=False,
            point_step=self._point_step, row_step=self._point_step * n, data=data,
            is_dense=True)


def block_dtype(msg: PointCloud2) -> np.dtype:
    """Return the structured numpy dtype of a block's rows (FLOAT64 fields only)."""
    for f in msg.fields:
        if f.datatype != PointField.FLOAT64 or f.count != 1:
            raise ValueError(f'field {f.name!r} (datatype {f.datatype}, count {f.count}) is '
                             f'not supported: must be FLOAT64 ({PointField.FLOAT64}), count 1')
    order = '>' if msg.is_bigendian else '<'
    return np.dtype({'names': [f.name for f in msg.fields],
                     'formats': [order + 'f8'] * len(msg.fields),
                     'offsets': [f.offset for f in msg.fields],
                     'itemsize': msg.point_step})


def decode_block(msg: PointCloud2) -> np.ndarray:
    """Return the rows of a block as a structured array (read-only view, fields by name)."""
    n = msg.width * msg.height
    if len(msg.data) != n * msg.point_step:
        raise ValueError(f'block data of {len(msg.data)} bytes is invalid: must be '
                         f'width * height * point_step = {n * msg.point_step}')
    return np.frombuffer(msg.data, dtype=block_dtype(msg), count=n)
