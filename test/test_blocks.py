"""Tests of the PointCloud2 block codec (rotor_bearing_sim.node.blocks)."""

from builtin_interfaces.msg import Time
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rotor_bearing_sim.node.blocks import (BlockEncoder, decode_block, force_fields,
                                           force_units, ns_from_stamp, stamp_from_ns,
                                           VIBRATION_FIELDS, VIBRATION_UNITS)
from sensor_msgs.msg import PointCloud2, PointField


def test_round_trip_through_serialization_is_exact():
    """Encode, serialize, deserialize, decode: the same float64 values, by name."""
    table = np.random.default_rng(0).standard_normal((200, 7))
    msg = BlockEncoder(VIBRATION_FIELDS, 'bearing').encode(table, 1_234_567_890_123)
    back = decode_block(deserialize_message(serialize_message(msg), PointCloud2))
    assert back.dtype.names == VIBRATION_FIELDS
    for i, name in enumerate(VIBRATION_FIELDS):
        assert np.array_equal(back[name], table[:, i])
    assert msg.header.stamp == Time(sec=1234, nanosec=567_890_123)
    assert msg.header.frame_id == 'bearing'


def test_layout_is_a_packed_little_endian_float64_table():
    """Blocks have height 1, width n, point_step 8 C, row_step 8 C n, FLOAT64 at 8 i."""
    names = force_fields(8)
    msg = BlockEncoder(names, 'bearing').encode(np.zeros((100, len(names))), 0)
    assert (msg.height, msg.width, msg.point_step, msg.row_step) == (1, 100, 80, 8000)
    assert not msg.is_bigendian and msg.is_dense
    assert [(f.name, f.offset, f.datatype, f.count) for f in msg.fields] == [
        (n, 8 * i, PointField.FLOAT64, 1) for i, n in enumerate(names)]
    assert len(msg.data) == 8000


def test_force_fields_and_units():
    """contact_forces columns: t, cage_angle, q_1 .. q_Nb; units s, rad, N."""
    assert force_fields(3) == ('t', 'cage_angle', 'q_1', 'q_2', 'q_3')
    assert force_units(3) == ('s', 'rad', 'N', 'N', 'N')
    assert len(VIBRATION_UNITS) == len(VIBRATION_FIELDS)


def test_decode_is_a_view_of_the_message_data():
    """decode_block is one numpy.frombuffer: no copy of the payload."""
    msg = BlockEncoder(('a', 'b'), 'f').encode(np.arange(6.0).reshape(3, 2), 0)
    block = decode_block(msg)
    assert not block.flags.owndata
    assert list(block['b']) == [1.0, 3.0, 5.0]


@pytest.mark.parametrize('ns', [0, 1, 999_999_999, 1_000_000_000, 86_400 * 10**9 + 5])
def test_stamp_conversion_is_exact(ns):
    """Integer nanoseconds <-> builtin_interfaces/Time without rounding."""
    assert ns_from_stamp(stamp_from_ns(ns)) == ns


def test_foreign_field_types_are_refused():
    """A cloud with a FLOAT32 field is not a block: ValueError names the field."""
    msg = BlockEncoder(('a',), 'f').encode(np.zeros((2, 1)), 0)
    msg.fields = [PointField(name='a', offset=0, datatype=PointField.FLOAT32, count=1)]
    with pytest.raises(ValueError, match="field 'a'"):
        decode_block(msg)


def test_truncated_data_is_refused():
    """Data shorter than width x point_step raises ValueError with both sizes."""
    msg = BlockEncoder(('a',), 'f').encode(np.zeros((4, 1)), 0)
    msg.data = bytes(24)
    with pytest.raises(ValueError, match='24 bytes is invalid: must be .* = 32'):
        decode_block(msg)


@pytest.mark.parametrize('names', [(), ('a', 'a')])
def test_bad_field_names_are_refused(names):
    """Field names must be unique and at least one."""
    with pytest.raises(ValueError, match='field names'):
        BlockEncoder(names, 'f')


def test_table_of_wrong_width_is_refused():
    """A table whose column count differs from the field names raises ValueError."""
    with pytest.raises(ValueError, match=r'must be \(n, 2\)'):
        BlockEncoder(('a', 'b'), 'f').encode(np.zeros((3, 3)), 0)
