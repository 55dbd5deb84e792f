"""Import recorded drive data (MATLAB ``.mat``, CSV, JSON or JSON Lines) into this project's MCAP
log format, one module per format on a shared part:

- :mod:`.common`: the log written (its metadata, the checks, the two passes over the samples,
  the time window), :func:`import_arrays`, the EMPS preset;
- :mod:`.mat`: MATLAB ``.mat`` files (scipy);
- :mod:`.csv`: delimited text, read by ``pyarrow.csv`` in blocks;
- :mod:`.json`: a JSON document holding an array of records, or JSON Lines.

The functions raise :class:`~servo_cli.common.errors.ServoCliError` (or ``ValueError``) with a
one-line message on bad input; they never print.
"""
from __future__ import annotations

from servo_cli.log.importers.common import (EMPS, EMPS_ATTRIBUTION, EMPS_LOOP, EMPS_PUBLISHED, ESTIMATOR_KEYS,
                                            LOOP_CONTROLLERS, ImportResult,
                                            check_parameters, import_arrays, import_metadata, sample_time_of)
from servo_cli.log.importers.csv import CSV_BLOCK_SIZE, TIME_UNITS, import_csv
from servo_cli.log.importers.json import import_json, is_json_lines
from servo_cli.log.importers.mat import import_mat

__all__ = [
    "CSV_BLOCK_SIZE",
    "EMPS",
    "EMPS_ATTRIBUTION",
    "EMPS_LOOP",
    "LOOP_CONTROLLERS",
    "EMPS_PUBLISHED",
    "ESTIMATOR_KEYS",
    "ImportResult",
    "TIME_UNITS",
    "check_parameters",
    "import_arrays",
    "import_csv",
    "import_json",
    "import_mat",
    "import_metadata",
    "is_json_lines",
    "sample_time_of",
]
