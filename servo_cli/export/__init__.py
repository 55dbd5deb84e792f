"""Exports of an identified model to other targets (rank 6, after ``tune``, before ``cli``).

- :mod:`servo_cli.export.firmware_header`: a model file as a self-contained C++17 header of
  ``constexpr`` parameters for a drive firmware (``servo-cli export-firmware``, docs/firmware.md).
"""
