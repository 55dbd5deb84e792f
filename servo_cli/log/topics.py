"""The topics and message schemas of a ``servo-cli simulate`` log (see docs/design.md, "Log").

Every field is ``float64`` (SI units) except ``DriveSample.encoder_counts`` (``int64``) and
``OnlineIdentification.excited`` (``bool``).
"""

from __future__ import annotations

from servo_cli.log.schema import MessageSchema

__all__ = [
    "CONTROL_TERMS",
    "CONTROL_TOPIC",
    "DISTURBANCE",
    "DRIVE_SAMPLE",
    "DRIVE_TOPIC",
    "ESTIMATE_TOPICS",
    "ESTIMATORS",
    "FORCE_ESTIMATE",
    "LOOP_INJECTION",
    "LOOP_INJECTION_TOPIC",
    "METADATA_NAME",
    "ONLINE_IDENTIFICATION_TOPIC",
    "PLANT_STATE",
    "REFERENCE",
    "REFERENCE_POSITION",
    "REFERENCE_TOPIC",
    "TOPIC_SCHEMAS",
    "TRUTH_FORCE_TOPIC",
    "TRUTH_STATE_TOPIC",
    "estimate_topic",
    "online_identification_schema",
    "split_topic_field",
]


def _f64(*names: str) -> list[tuple[str, str]]:
    return [(n, "float64") for n in names]


#: ``/drive``: the measurement at ``t_n`` and the voltage applied from ``t_n`` on.
DRIVE_SAMPLE = MessageSchema(
    "servo_uio/msg/DriveSample", [("encoder_counts", "int64"), *_f64("position", "voltage")]
)
#: ``/truth/state``: the true plant state.
PLANT_STATE = MessageSchema("servo_uio/msg/PlantState", _f64("position", "velocity"))
#: ``/truth/force``: the true lumped disturbance and its parts.
DISTURBANCE = MessageSchema(
    "servo_uio/msg/Disturbance", _f64("total", "friction", "ripple", "load", "position_force")
)
#: ``/reference``: the desired trajectory and its analytic derivatives.
REFERENCE = MessageSchema("servo_uio/msg/Reference", _f64("position", "velocity", "acceleration"))
#: ``/reference`` of an imported log: the drive's recorded position reference only.
REFERENCE_POSITION = MessageSchema("servo_uio/msg/ReferencePosition", _f64("position"))
#: ``/loop_injection`` of an imported log: a voltage added to the drive's loop output (EMPS
#: PULSES: ``pulses_N``), so the recorded voltage = the loop's command + this.
LOOP_INJECTION = MessageSchema("servo_uio/msg/LoopInjection", _f64("voltage"))
#: ``/estimate/<name>``: one estimator's disturbance estimate ``F_hat(t_n)``.
FORCE_ESTIMATE = MessageSchema("servo_uio/msg/ForceEstimate", _f64("force"))
#: ``/control``: the terms of the control law (22) and the saturated voltage.
CONTROL_TERMS = MessageSchema(
    "servo_uio/msg/ControlTerms",
    _f64(
        "tracking_error",
        "sliding_variable",
        "feedback",
        "compensation",
        "damping",
        "feedforward",
        "command",
        "voltage",
        "position_feedforward",
    ),
)

def online_identification_schema(fields: tuple[str, ...]) -> MessageSchema:
    """``/online_identification`` (``replay --online-identify -o OUT.mcap``): the recursive
    identifier's estimates at each sample, with identify's names (``b``, ``a``,
    ``friction_coulomb``, ``offset``; or ``friction_coulomb_positive``/``_negative``), their
    standard errors ``<name>_stderr`` (float64) and ``excited`` (bool)."""
    asymmetric = "friction_coulomb_positive" in fields
    name = "servo_uio/msg/OnlineIdentificationAsymmetric" if asymmetric else "servo_uio/msg/OnlineIdentification"
    return MessageSchema(name, [(f, "bool" if f == "excited" else "float64") for f in fields])


DRIVE_TOPIC = "/drive"
TRUTH_STATE_TOPIC = "/truth/state"
TRUTH_FORCE_TOPIC = "/truth/force"
REFERENCE_TOPIC = "/reference"
LOOP_INJECTION_TOPIC = "/loop_injection"
CONTROL_TOPIC = "/control"
#: A replay's output with --online-identify: the identifier's traces (online_identification_schema).
ONLINE_IDENTIFICATION_TOPIC = "/online_identification"
#: Estimator names, in log order.
ESTIMATORS = ("uio", "eso", "ndo", "smo")
#: Estimator name -> topic.
ESTIMATE_TOPICS = {name: f"/estimate/{name}" for name in ESTIMATORS}

#: Every topic of a simulation log -> its schema, in the order the channels are written.
TOPIC_SCHEMAS: dict[str, MessageSchema] = {
    DRIVE_TOPIC: DRIVE_SAMPLE,
    TRUTH_STATE_TOPIC: PLANT_STATE,
    TRUTH_FORCE_TOPIC: DISTURBANCE,
    REFERENCE_TOPIC: REFERENCE,
    **{topic: FORCE_ESTIMATE for topic in ESTIMATE_TOPICS.values()},
    CONTROL_TOPIC: CONTROL_TERMS,
}

#: Name of the Metadata record holding the run's parameters.
METADATA_NAME = "servo_uio"


def estimate_topic(estimator: str) -> str:
    """Topic of an estimator's estimate, e.g. ``estimate_topic("uio") == "/estimate/uio"``."""
    try:
        return ESTIMATE_TOPICS[estimator]
    except KeyError:
        raise ValueError(
            f"unknown estimator {estimator!r}; expected one of {', '.join(ESTIMATORS)}"
        ) from None


def split_topic_field(spec: str) -> tuple[str, str]:
    """Split a ``topic:field`` reference (as in the metadata, e.g. ``/drive:position``).

    The split is at the last ``:``; both parts must be non-empty.
    """
    topic, sep, name = spec.rpartition(":")
    if not sep or not topic or not name:
        raise ValueError(f"expected 'topic:field', got {spec!r}")
    return topic, name
