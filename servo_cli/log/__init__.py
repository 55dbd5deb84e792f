"""Bulk MCAP logs: numpy blocks in, numpy blocks out (pure Python + numpy + zstandard).

- :class:`LogWriter` writes ``ros2``-profile, zstd-chunked, fully indexed MCAP files,
  atomically and deterministically, from columns of samples.
- :class:`LogReader` reads them (or any MCAP file, or a rosbag2 directory of split MCAP files)
  chunk by chunk into arrays per topic and field, each topic in log-time order; a truncated
  recording is recovered up to its cut (:class:`LogDamage`).
- :class:`MessageSchema` describes a fixed-layout ROS 2 message; :mod:`.topics` holds the
  schemas and topics of a ``servo-cli simulate`` log.
"""

from servo_cli.log import topics
from servo_cli.log.channel import ChannelInfo
from servo_cli.log.damage import LogDamage, LogDamageWarning, damage_handler
from servo_cli.log.decode import FixedLayoutCdrDecoder, PayloadDecoder
from servo_cli.log.errors import LogFormatError, UnsupportedChannelError
from servo_cli.log.limits import DecompressionLimits
from servo_cli.log.reader import TIME_KEY, LogReader, LogStatistics
from servo_cli.log.schema import MessageSchema, parse_ros2msg
from servo_cli.log.writer import DEFAULT_CHUNK_SIZE, LogWriter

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
