"""No-clobber uploads and clean interrupts against moto's S3 server (docs/errors.md,
"Outputs" and "Interrupts"): the final upload is conditional (IfNoneMatch: *) on PutObject
and on CompleteMultipartUpload, an object that appeared meanwhile is not replaced and this
run's result is kept next to it; a SIGINT during a multipart upload aborts it (no incomplete
upload left) and removes the local staging folder."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from s3server import BUCKET

from servo_cli.common import outputs, publish, storage


def _conditional(s3, key: str, size: int, monkeypatch) -> None:
    monkeypatch.setenv(storage.UPLOAD_PART_ENV, "5")  # 5 MiB parts: 12 MiB is a multipart upload
    url = s3.url(key)
    outputs.check_output(url, force=False)
    mine = os.urandom(size)
    with pytest.raises(publish.OutputAppearedError) as info:
        with storage.open_output(url) as fh:
            fh.write(mine)
            s3.client.put_object(Bucket=BUCKET, Key=key, Body=b"theirs")  # another run finished first
    assert s3.client.get_object(Bucket=BUCKET, Key=key)["Body"].read() == b"theirs"
    kept = info.value.kept
    assert kept == s3.url(publish.conflict_name(key))
    assert s3.client.get_object(Bucket=BUCKET, Key=kept.split(f"{BUCKET}/", 1)[1])["Body"].read() == mine
    assert s3.client.list_multipart_uploads(Bucket=BUCKET).get("Uploads", []) == []


def test_put_object_is_conditional(s3, monkeypatch):
    _conditional(s3, "noclobber/small.bin", 1000, monkeypatch)


def test_complete_multipart_upload_is_conditional(s3, monkeypatch):
    _conditional(s3, "noclobber/large.bin", 12 << 20, monkeypatch)


def test_force_replaces_the_object(s3):
    key = "noclobber/forced.bin"
    url = s3.url(key)
    outputs.check_output(url, force=True)
    with storage.open_output(url) as fh:
        fh.write(b"mine")
        s3.client.put_object(Bucket=BUCKET, Key=key, Body=b"theirs")
    assert s3.client.get_object(Bucket=BUCKET, Key=key)["Body"].read() == b"mine"


@pytest.fixture(scope="module")
def long_log(tmp_path_factory):
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "reliability"))
    from reliability_helpers import drive_log

    return drive_log(tmp_path_factory.mktemp("long") / "long.mcap", 300_000, chunk_size=1 << 20)


def test_sigint_during_a_multipart_upload_aborts_it(s3, long_log, tmp_path):
    """replay -o s3://.../est.csv (about 30 MB: 5 MiB parts), SIGINT once the multipart upload
    has begun: exit 130, "interrupted", no object, no incomplete upload, no staging folder."""
    key = "noclobber/killed/est.csv"
    staging = tmp_path / "tmp"
    staging.mkdir()
    env = {**os.environ, storage.UPLOAD_PART_ENV: "5", "TMPDIR": str(staging)}
    proc = subprocess.Popen([sys.executable, "-m", "servo_cli", "replay", str(long_log), "-o", s3.url(key), "-q"],
                            cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # not an inherited SIG_IGN
    deadline = time.monotonic() + 60
    while not s3.client.list_multipart_uploads(Bucket=BUCKET, Prefix=key).get("Uploads"):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no multipart upload began"
        time.sleep(0.005)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert [line for line in err.splitlines() if line.strip()] == ["interrupted"]
    assert s3.client.list_multipart_uploads(Bucket=BUCKET, Prefix=key).get("Uploads", []) == []
    assert s3.keys("noclobber/killed/") == []
    assert list(staging.iterdir()) == []
