"""atheris target: any bytes as an MCAP file through the log reader and the CLI's readers.

    python fuzz/fuzz_log_reader.py CORPUS_DIR -runs=N -max_total_time=S [libFuzzer flags]

See harness.py for the contract; a violation raises harness.Finding (a crash for libFuzzer,
which saves the input as crash-<sha1>). Seeds: python fuzz/seeds.py OUT (OUT/log).
"""
import sys
from pathlib import Path

import atheris

sys.path.insert(0, str(Path(__file__).resolve().parent))

import harness  # noqa: E402
from instrument import instrument_modules  # noqa: E402

instrument_modules(("servo_cli", "harness", "mcap_ros2"))


def test_one_input(data: bytes) -> None:
    harness.check_log_bytes(data)


if __name__ == "__main__":
    atheris.Setup(sys.argv, test_one_input)
    atheris.Fuzz()
