"""MessageSchema: ros2msg text, CDR layout (checked against rosbags), parsing, project topics."""

from __future__ import annotations

import numpy as np
import pytest
from logdata import ALL_TYPES, columns
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from servo_cli.log import MessageSchema, parse_ros2msg, topics
from servo_cli.log.schema import CDR_ENCAPSULATION_LE


def test_text_and_layout_of_mixed_fields():
    s = MessageSchema(
        "pkg/msg/Mixed",
        [("a", "uint8"), ("b", "float64"), ("c", "int16"), ("d", "int32"), ("e", "bool")],
    )
    assert s.text == "uint8 a\nfloat64 b\nint16 c\nint32 d\nbool e\n"
    assert s.encoding == "ros2msg"
    offsets = {name: s.dtype.fields[name][1] for name in s.field_names}
    # aligned to own size after the 4-byte encapsulation header; no trailing padding
    assert offsets == {"a": 0, "b": 8, "c": 16, "d": 20, "e": 24}
    assert s.size == 25


def test_cdr_layout_matches_rosbags_serializer():
    """Bytes packed through the dtype equal rosbags' own CDR serialisation, field by field."""
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(ALL_TYPES.text, ALL_TYPES.name))
    cls = store.types[ALL_TYPES.name]
    values = columns(ALL_TYPES, 5, seed=7)
    packed = np.zeros(5, ALL_TYPES.dtype)
    for name in ALL_TYPES.field_names:
        packed[name] = values[name]
    for i in range(5):
        msg = cls(**{name: values[name][i].item() for name in ALL_TYPES.field_names})
        expected = bytes(store.serialize_cdr(msg, ALL_TYPES.name))
        assert expected == CDR_ENCAPSULATION_LE + packed[i].tobytes()


def test_schema_validation():
    with pytest.raises(ValueError, match="no fields"):
        MessageSchema("pkg/msg/Empty", [])
    with pytest.raises(ValueError, match="duplicate"):
        MessageSchema("pkg/msg/Dup", [("x", "float64"), ("x", "int64")])
    with pytest.raises(ValueError, match="string"):
        MessageSchema("pkg/msg/S", [("name", "string")])
    with pytest.raises(ValueError, match="field name"):
        MessageSchema("pkg/msg/S", [("2x", "float64")])
    with pytest.raises(ValueError, match="schema name"):
        MessageSchema("", [("x", "float64")])


def test_schemas_are_equal_by_value_and_hashable():
    a = MessageSchema("pkg/msg/A", [("x", "float64")])
    assert a == MessageSchema("pkg/msg/A", (("x", "float64"),))
    assert a != MessageSchema("pkg/msg/A", [("x", "float32")])
    assert len({a, MessageSchema("pkg/msg/A", [("x", "float64")])}) == 1


def test_parse_round_trip_and_ignored_lines():
    assert parse_ros2msg(ALL_TYPES.name, ALL_TYPES.text) == ALL_TYPES
    text = """# A header comment
int32 MODE_FAST=1   # constant
string NAME="x#y"
float64 position  # m
  float64 velocity 0.5
uint8 flags

================================================================================
MSG: other/msg/Thing
string ignored
"""
    parsed = parse_ros2msg("pkg/msg/State", text)
    assert parsed is not None
    assert parsed.fields == (("position", "float64"), ("velocity", "float64"), ("flags", "uint8"))


@pytest.mark.parametrize(
    "text",
    [
        "string name\n",
        "float64[] samples\n",
        "float64[3] vector\n",
        "float64[<=3] bounded\n",
        "string<=8 short\n",
        "builtin_interfaces/Time stamp\nfloat64 x\n",
        "Header header\n",
        "# only a comment\n",
        "",
        "float64 x\nfloat64 x\n",
        "float64\n",
    ],
)
def test_parse_returns_none_for_non_fixed_layouts(text):
    assert parse_ros2msg("pkg/msg/T", text) is None


def test_project_topics_match_design():
    expected = {
        "/drive": (
            "servo_uio/msg/DriveSample",
            [("encoder_counts", "int64"), ("position", "float64"), ("voltage", "float64")],
        ),
        "/truth/state": ("servo_uio/msg/PlantState", ["position", "velocity"]),
        "/truth/force": ("servo_uio/msg/Disturbance", ["total", "friction", "ripple", "load", "position_force"]),
        "/reference": ("servo_uio/msg/Reference", ["position", "velocity", "acceleration"]),
        "/estimate/uio": ("servo_uio/msg/ForceEstimate", ["force"]),
        "/estimate/eso": ("servo_uio/msg/ForceEstimate", ["force"]),
        "/estimate/ndo": ("servo_uio/msg/ForceEstimate", ["force"]),
        "/estimate/smo": ("servo_uio/msg/ForceEstimate", ["force"]),
        "/control": (
            "servo_uio/msg/ControlTerms",
            [
                "tracking_error",
                "sliding_variable",
                "feedback",
                "compensation",
                "damping",
                "feedforward",
                "command",
                "voltage",
                "position_feedforward",
            ],
        ),
    }
    assert list(topics.TOPIC_SCHEMAS) == list(expected)
    for topic, (name, fields) in expected.items():
        schema = topics.TOPIC_SCHEMAS[topic]
        fields = [f if isinstance(f, tuple) else (f, "float64") for f in fields]
        assert schema.name == name
        assert list(schema.fields) == fields
    assert topics.estimate_topic("smo") == "/estimate/smo"
    with pytest.raises(ValueError, match="unknown estimator"):
        topics.estimate_topic("kalman")
    assert topics.split_topic_field("/drive:position") == ("/drive", "position")
    with pytest.raises(ValueError):
        topics.split_topic_field("/drive")
