"""``servo-cli export-firmware``: a model file as a C++17 header of ``constexpr`` parameters."""
from __future__ import annotations

import click

from servo_cli.common.outputs import atomic_file, check_output
from servo_cli.common.redact import display
from servo_cli.export.firmware_header import DEFAULT_NAMESPACE, export_firmware


@click.command(epilog="""\b
Examples:
  servo-cli export-firmware axis-model.toml -o axis_model.hpp
  servo-cli export-firmware axis-model.toml -o axis_model.hpp --k 2e-3 --dt 1e-4 --force
  servo-cli export-firmware x.toml -o x_axis.hpp --namespace drive::x_axis

\b
The header (docs/firmware.md, "The model in a firmware") includes the servo_uio headers and
defines, in the namespace: uio_params (Uio<float>::Params {a, b, k, dt}: a, b from [plant], k
from [identification] k or --k, dt from [identification] sample_time or --dt, checked like
Uio<float>::validate), friction (the model's friction per direction, with its offset), one
PositionForceMap<float, N>::Params per position force term, the class PositionForce (their
sum) and model_force(pf, x, v). Values are floats with 9 significant digits; the comment names
the model file and the identification's provenance (no paths, no secrets).""")
@click.argument("model", metavar="MODEL.toml", type=click.Path())
@click.option("-o", "--output", type=click.Path(), required=True, help="Header to write (.hpp).")
@click.option("--k", "k", type=float, default=None, help="UIO filter constant [s] (default: [identification] k).")
@click.option("--dt", "dt", type=float, default=None,
              help="The firmware's fixed sample time [s] (default: [identification] sample_time).")
@click.option("--namespace", default=DEFAULT_NAMESPACE, show_default=True, help="C++ namespace of the definitions.")
@click.option("--force", is_flag=True, help="Overwrite an existing output file.")
def export_firmware_command(model, output, k, dt, namespace, force):
    """Write a model file's parameters as a C++17 header for a firmware."""
    check_output(output, force=force, inputs=(model,))
    header = export_firmware(model, k=k, dt=dt, namespace=namespace)
    with atomic_file(output, "w") as fh:
        fh.write(header.text)
    u = header.uio
    terms = ", ".join(f"N = {t.capacity}" for t in header.terms) or "none"
    click.echo(f"wrote {display(output)}: Uio<float>::Params {{a = {u['a']:.9g}, b = {u['b']:.9g}, k = {u['k']:.9g}, "
               f"dt = {u['dt']:.9g}}}; friction {header.friction_model}; position force terms: {terms}")
