"""Object names that are not plain (issue 21; docs/errors.md, "Untrusted bags and names"), on
moto's S3 server: ``s3a://`` and ``s3://`` naming one object are one input (refused as an
output, ``--force`` or not); a key with ``..`` fills ``{parent}`` with ``__`` and the output
stays in its folder; a ``#`` or ``?`` in a key is part of the stem."""
from __future__ import annotations

import contextlib
import io

import pytest

from servo_cli.cli.app import main

from s3server import BUCKET


def invoke(args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err, err
    return lines[0]


@pytest.fixture
def odd_keys(s3):
    """Copies of run_a under keys with ``..``, ``#`` and ``?``; removed after the test."""
    keys = ["odd/../dots.mcap", "odd/a#1.mcap", "odd/a#2.mcap", "odd/q?x=1.mcap"]
    for key in keys:
        s3.client.upload_file(s3.local["runs/run_a.mcap"], BUCKET, key)
    yield keys
    for key in keys + [k for k in s3.keys("est21/")]:
        s3.client.delete_object(Bucket=BUCKET, Key=key)


@pytest.mark.parametrize("src, out", [("s3://{b}/runs/run_a.mcap", "s3a://{b}/runs/run_a.mcap"),
                                      ("s3a://{b}/runs/run_a.mcap", "s3://{b}/runs/run_a.mcap"),
                                      ("s3://{b}/runs/run_a.mcap", "s3n://{b}/runs//run_a.mcap")])
def test_s3a_and_s3_are_one_input(s3, src, out):
    """Was: ``replay s3://b/k -o s3a://b/k --force`` overwrote the input object."""
    src, out = src.format(b=BUCKET), out.format(b=BUCKET)
    before = s3.get("runs/run_a.mcap"), s3.get("runs/run_b.mcap")
    for force in ((), ("--force",)):
        code, _, err = invoke(["replay", src, "--estimator", "uio", "-q", "-o", out, *force])
        assert code == 1
        assert one_line(err) == f"error: {out}: refusing to overwrite the input file {src}"
    # several logs, an -o pattern under the other scheme
    pattern = out.replace("run_a.mcap", "{stem}.mcap")
    code, _, err = invoke(["replay", src, src.replace("run_a", "run_b"), "--estimator", "uio", "-q",
                           "--backend", "serial", "-o", pattern, "--force"])
    assert code == 1 and "refusing to overwrite the input file" in one_line(err)
    assert (s3.get("runs/run_a.mcap"), s3.get("runs/run_b.mcap")) == before


def test_the_s3a_scheme_reads_the_same_log(s3):
    code, out_a, err = invoke(["info", f"s3a://{BUCKET}/runs/run_a.mcap"])
    assert code == 0, err
    code, out_s, _ = invoke(["info", f"s3://{BUCKET}/runs/run_a.mcap"])
    assert out_a.replace("s3a://", "s3://") == out_s


def test_odd_keys_fill_safe_patterns(s3, odd_keys):
    """``..`` in a key gives ``{parent}`` ``__`` (was ``..``: the output left ``est21/``); ``#``
    and ``?`` stay in the stem (was: cut at ``#``, so a#1 and a#2 both wrote ``a``)."""
    logs = [s3.url(k) for k in odd_keys]
    code, out, err = invoke(["replay", *logs, "--estimator", "uio", "-q", "--backend", "serial", "--json",
                             "-o", f"s3://{BUCKET}/est21/{{parent}}/{{stem}}.csv"])
    assert code == 0, err
    assert s3.keys("est21/") == ["est21/__/dots.csv", "est21/odd/a#1.csv", "est21/odd/a#2.csv",
                                 "est21/odd/q?x=1.csv"]
    assert s3.keys("dots") == [] and not s3.has("est21/dots.csv")


def test_a_glob_matching_one_object_keeps_the_pattern(s3, odd_keys):
    code, _, err = invoke(["replay", f"s3://{BUCKET}/odd/a#1*", "--estimator", "uio", "-q",
                           "-o", f"s3://{BUCKET}/est21/{{parent}}-{{stem}}.csv"])
    assert code == 0, err
    assert s3.keys("est21/") == ["est21/odd-a#1.csv"]
