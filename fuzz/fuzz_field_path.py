"""atheris target: any text as a field path, parsed, formatted back and followed through messages.

    python fuzz/fuzz_field_path.py CORPUS_DIR -runs=N -max_total_time=S [libFuzzer flags]

See harness.py for the contract (only FieldPathError; format/parse round trip). Seeds:
python fuzz/seeds.py OUT (OUT/field_path).
"""
import sys
from pathlib import Path

import atheris

sys.path.insert(0, str(Path(__file__).resolve().parent))

import harness  # noqa: E402
from instrument import instrument_modules  # noqa: E402

instrument_modules(("servo_cli", "harness", "mcap_ros2"))


def test_one_input(data: bytes) -> None:
    harness.check_field_path(data)


if __name__ == "__main__":
    atheris.Setup(sys.argv, test_one_input)
    atheris.Fuzz()
