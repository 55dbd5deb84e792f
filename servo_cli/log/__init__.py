"""Bulk MCAP logs: numpy blocks in, numpy blocks out (pure Python + numpy + zstandard).

- :class:`LogWriter` writes ``ros2``-profile, zstd-chunked, fully indexed MCAP files,
  atomically and deterministically, from columns of samples.
- :class:`LogReader` reads them (or any MCAP file, or a rosbag2 directory of split MCAP files)
  chunk by chunk into arrays per topic and field, each topic in log-time order; a truncated
  recording is recovered up to its cut (:class:`LogDamage`).
- :class:`MessageSchema` describes a fixed-layout ROS 2 message; :mod:`.topics` holds the
  schemas and topics of a ``servo-cli simulate`` log.
"""

#: Each public name and its module (None: a submodule), imported on first use (module ``__getattr__``, PEP 562):
#: ``servo_cli.log.damage`` or ``.errors`` alone do not import the reader, numpy or the extension.
_LAZY = {
    "topics": None,
    "ChannelInfo": "servo_cli.log.channel",
    "LogDamage": "servo_cli.log.damage",
    "LogDamageWarning": "servo_cli.log.damage",
    "damage_handler": "servo_cli.log.damage",
    "FixedLayoutCdrDecoder": "servo_cli.log.decode",
    "PayloadDecoder": "servo_cli.log.decode",
    "LogFormatError": "servo_cli.log.errors",
    "UnsupportedChannelError": "servo_cli.log.errors",
    "DecompressionLimits": "servo_cli.log.limits",
    "TIME_KEY": "servo_cli.log.reader",
    "LogReader": "servo_cli.log.reader",
    "LogStatistics": "servo_cli.log.reader",
    "MessageSchema": "servo_cli.log.schema",
    "parse_ros2msg": "servo_cli.log.schema",
    "DEFAULT_CHUNK_SIZE": "servo_cli.log.writer",
    "LogWriter": "servo_cli.log.writer",
}


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    module = _LAZY[name]
    if module is None:  # a submodule
        value = importlib.import_module(f"{__name__}.{name}")
    else:
        value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "TIME_KEY",
    "ChannelInfo",
    "DecompressionLimits",
    "LogDamage",
    "LogDamageWarning",
    "FixedLayoutCdrDecoder",
    "LogFormatError",
    "LogReader",
    "LogStatistics",
    "LogWriter",
    "MessageSchema",
    "PayloadDecoder",
    "UnsupportedChannelError",
    "damage_handler",
    "parse_ros2msg",
    "topics",
]
