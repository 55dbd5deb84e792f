"""Issue 21: no secret of a URL in any output; names escaped on the terminal; bad credentials
name the URL.

A presigned-style URL (``https://host/run.mcap?X-Amz-Credential=...&X-Amz-Signature=...``)
is served by a local HTTP server that answers 403 unless the query holds the right signature;
its query and its userinfo must not appear in stdout, stderr, ``--json``, the summary table or
the MCAP output's metadata.
"""
from __future__ import annotations

import json
import os
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import pytest
from reliability_helpers import cli, drive_log

from servo_cli.common.redact import base_name, display, escape, redact, redact_text
from servo_cli.log import LogReader

pytest.importorskip("aiohttp", reason="fsspec's http filesystem needs aiohttp")

SIGNATURE = "f00dfacecafebabe0123456789abcdef"
TOKEN = "IQoJb3JpZ2luX2VjEXAMPLETOKEN"
CREDENTIAL = "AKIAEXAMPLEKEY%2F20261220%2Fus-east-1%2Fs3%2Faws4_request"
QUERY = (f"X-Amz-Algorithm=AWS4-HMAC-SHA256&X-Amz-Credential={CREDENTIAL}&X-Amz-Date=20261220T110000Z"
         f"&X-Amz-Expires=3600&X-Amz-Security-Token={TOKEN}&X-Amz-SignedHeaders=host&X-Amz-Signature={SIGNATURE}")
SECRETS = (SIGNATURE, TOKEN, "AKIAEXAMPLEKEY", "hunter2")


def _handler(root: Path):
    class Presigned(BaseHTTPRequestHandler):
        """GET/HEAD with Range of files in ``root``; 403 unless X-Amz-Signature is right."""

        def log_message(self, *args):  # quiet
            pass

        def _file(self) -> Path | None:
            parts = urlsplit(self.path)
            if parse_qs(parts.query).get("X-Amz-Signature") != [SIGNATURE]:
                self.send_response(403)
                self.send_header("Content-Length", "0")
                self.end_headers()
                return None
            f = root / parts.path.lstrip("/")
            if not f.is_file():
                self.send_response(404)
                self.send_header("Content-Length", "0")
                self.end_headers()
                return None
            return f

        def do_HEAD(self):
            f = self._file()
            if f is not None:
                self.send_response(200)
                self.send_header("Content-Length", str(f.stat().st_size))
                self.send_header("Accept-Ranges", "bytes")
                self.end_headers()

        def do_GET(self):
            f = self._file()
            if f is None:
                return
            data = f.read_bytes()
            rng = self.headers.get("Range")
            if rng and rng.startswith("bytes="):
                lo, _, hi = rng[6:].partition("-")
                lo = int(lo)
                hi = min(int(hi) if hi else len(data) - 1, len(data) - 1)
                body = data[lo:hi + 1]
                self.send_response(206)
                self.send_header("Content-Range", f"bytes {lo}-{hi}/{len(data)}")
            else:
                body = data
                self.send_response(200)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Accept-Ranges", "bytes")
            self.end_headers()
            self.wfile.write(body)

    return Presigned


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("presigned")
    drive_log(root / "run.mcap", 3000)
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), _handler(root))
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()
    httpd.server_close()


def _no_secret(*texts: str) -> None:
    for text in texts:
        for secret in SECRETS:
            assert secret not in text, (secret, text[:500])


def test_redact_helper():
    url = f"https://user:hunter2@bucket.s3.amazonaws.com/runs/a.mcap?{QUERY}#frag"
    assert redact(url) == "https://<redacted>@bucket.s3.amazonaws.com/runs/a.mcap?<redacted>#<redacted>"
    assert redact("s3://b/k.mcap") == "s3://b/k.mcap"
    assert redact("runs/a?b.mcap") == "runs/a?b.mcap"  # a local path keeps its '?'
    assert redact("https://h/x?") == "https://h/x?<redacted>"
    assert redact("http://[::1/x?sig=s3cr3t") is not None and "s3cr3t" not in redact("http://[::1/x?sig=s3cr3t")
    assert redact_text(f"error: 'https://h/a.mcap?{QUERY}': Forbidden") == "error: 'https://h/a.mcap?<redacted>': Forbidden"
    assert base_name(f"https://h/runs/a.mcap?{QUERY}") == "a.mcap"
    assert escape("a\nb\x1b[2J") == "a\\nb\\x1b[2J"
    assert display(f"https://h/a\n.mcap?{QUERY}") == "https://h/a\\n.mcap?<redacted>"
    assert redact(redact(url)) == redact(url)  # idempotent (JSON redacts an already redacted source)
    assert redact_text(redact_text(f"x https://h/a?{QUERY}: no")) == "x https://h/a?<redacted>: no"


def test_replay_presigned_url_no_secret_anywhere(server, tmp_path):
    url = f"{server}/run.mcap?{QUERY}"
    out = tmp_path / "est.mcap"
    r = cli("replay", url, "--estimator", "uio", "-o", out, "-q")
    assert r.code == 0, r.err
    _no_secret(r.out, r.err)
    assert "run.mcap?<redacted>" in r.out
    with LogReader(out) as reader:
        meta = reader.metadata
    _no_secret(json.dumps(meta), out.read_bytes().decode("latin-1"))
    assert meta["servo_uio"]["source_file"] == "run.mcap"

    r = cli("replay", url, "--estimator", "uio", "--json")
    assert r.code == 0, r.err
    _no_secret(r.out, r.err)
    assert json.loads(r.out)["source"] == f"{server}/run.mcap?<redacted>"

    summary = tmp_path / "summary.csv"
    r = cli("replay", url, "--estimator", "uio", "--summary", summary, "--backend", "serial", "-q")
    assert r.code == 0, r.err
    _no_secret(r.out, r.err, summary.read_text())


def test_info_presigned_url(server):
    url = f"{server}/run.mcap?{QUERY}"
    for args in ((), ("--json",)):
        r = cli("info", url, *args)
        assert r.code == 0, r.err
        _no_secret(r.out, r.err)
        assert "<redacted>" in r.out


def test_bad_credentials_name_the_url(server):
    """A wrong signature (403): the error names the URL, redacted; userinfo goes too."""
    bad = f"http://user:hunter2@127.0.0.1:{server.rsplit(':', 1)[1]}/run.mcap?{QUERY.replace(SIGNATURE, 'deadbeef' * 4)}"
    for args in (("replay", bad, "--estimator", "uio"), ("info", bad)):
        r = cli(*args)
        assert r.code == 1, (r.out, r.err)
        _no_secret(r.out, r.err)
        assert "deadbeef" not in r.err
        assert r.err.startswith("error: ") and r.err.count("\n") == 1, r.err
        assert "/run.mcap?<redacted>" in r.err, r.err
        assert "Traceback" not in r.err


def test_many_logs_failed_row_redacted(server, tmp_path):
    good = f"{server}/run.mcap?{QUERY}"
    missing = f"{server}/nope.mcap?{QUERY}"
    r = cli("replay", good, missing, "--estimator", "uio", "--json", "--backend", "serial")
    assert r.code == 1
    _no_secret(r.out, r.err)
    rows = json.loads(r.out)
    assert rows[1]["source"].endswith("nope.mcap?<redacted>") and rows[1]["error"]
    r = cli("replay", good, missing, "--estimator", "uio", "--backend", "serial", "-q")
    _no_secret(r.out, r.err)


# ---------------------------------------------------------------------------------------------
# names with line breaks and escape sequences

NASTY = "run\n\x1b[2Jerror: fake\x07"


def test_newline_and_escape_file_names(tmp_path):
    log = tmp_path / f"{NASTY}.mcap"
    drive_log(log, 3000)
    for args in (("info", log), ("replay", log, "--estimator", "uio"), ("replay", log, "--estimator", "uio", "--json")):
        r = cli(*args)
        assert r.code == 0, r.err
        assert "\x1b" not in r.out + r.err and "\x07" not in r.out + r.err
        if "--json" in args:
            assert json.loads(r.out)["source"] == os.fspath(log)  # JSON escapes it itself
        else:
            assert "run\\n\\x1b[2Jerror: fake\\x07" in r.out
            assert not any(line.startswith("\x1b") or line.startswith("error: fake") for line in r.out.splitlines())
    out = tmp_path / f"{NASTY}.csv"
    r = cli("replay", log, "--estimator", "uio", "-o", out, "-q")
    assert r.code == 0, r.err
    assert "\x1b" not in r.out and "wrote " in r.out and r.out.count("\n") == r.out.count("\n")
    assert [line for line in r.out.splitlines() if line.startswith("wrote ")] == [f"wrote {escape(os.fspath(out))}"]


def test_missing_nasty_name_one_line_error(tmp_path):
    r = cli("replay", tmp_path / f"{NASTY}.mcap")
    assert r.code == 1
    assert r.err.count("\n") == 1 and "\x1b" not in r.err


# ---------------------------------------------------------------------------------------------
# bad credentials on S3 (moto enforcing signatures): the error names the URL

@pytest.fixture(scope="module")
def s3_auth(tmp_path_factory):
    """A moto server (its own process) that checks signatures, holding fleet/runs/run.mcap;
    yields a function that sets the environment to a given key and secret."""
    pytest.importorskip("moto.server")
    pytest.importorskip("s3fs")
    boto3 = pytest.importorskip("boto3")
    import socket
    import subprocess
    import sys
    import time
    import urllib.request

    import s3fs

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    keys = ("AWS_ACCESS_KEY_ID", "AWS_SECRET_ACCESS_KEY", "AWS_DEFAULT_REGION", "AWS_ENDPOINT_URL",
            "AWS_SESSION_TOKEN", "AWS_PROFILE")
    saved = {k: os.environ.get(k) for k in keys}
    try:
        for _ in range(300):
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                time.sleep(0.1)
        endpoint = f"http://127.0.0.1:{port}"
        log = drive_log(tmp_path_factory.mktemp("s3auth") / "run.mcap", 3000)
        admin = boto3.client("s3", endpoint_url=endpoint, aws_access_key_id="testing",
                             aws_secret_access_key="testing", region_name="us-east-1")
        admin.create_bucket(Bucket="fleet")
        admin.upload_file(str(log), "fleet", "runs/run.mcap")
        urllib.request.urlopen(urllib.request.Request(f"{endpoint}/moto-api/reset-auth", data=b"0", method="POST",
                                                      headers={"Content-Type": "text/plain"}))

        def use(key: str, secret: str) -> None:
            os.environ.update({"AWS_ACCESS_KEY_ID": key, "AWS_SECRET_ACCESS_KEY": secret,
                               "AWS_DEFAULT_REGION": "us-east-1", "AWS_ENDPOINT_URL": endpoint})
            os.environ.pop("AWS_SESSION_TOKEN", None)
            os.environ.pop("AWS_PROFILE", None)
            s3fs.S3FileSystem.clear_instance_cache()

        yield use
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        s3fs.S3FileSystem.clear_instance_cache()
        proc.terminate()
        proc.wait(timeout=10)


@pytest.mark.parametrize("command", ["info", "replay", "identify"])
def test_s3_bad_credentials_name_the_url(s3_auth, command):
    s3_auth("AKIANOSUCHKEY0000000", "hunter2-not-a-secret-key")
    url = f"s3://fleet/runs/run.mcap?versionId={TOKEN}"
    r = cli(command, url)
    assert r.code == 1, (r.out, r.err)
    assert r.err.startswith("error: s3://fleet/runs/run.mcap?<redacted>: "), r.err
    assert r.err.count("\n") == 1 and "Traceback" not in r.err
    _no_secret(r.out, r.err)
    r = cli(command, "s3://fleet/runs/run.mcap")
    assert r.code == 1 and r.err.startswith("error: s3://fleet/runs/run.mcap: "), r.err


def test_model_file_url_not_copied_into_the_output(tmp_path):
    """A model file whose [identification] source is a presigned URL: replay -o records the
    model's tables in the output's metadata, redacted."""
    log = drive_log(tmp_path / "run.mcap", 3000)
    model = tmp_path / "m.toml"
    model.write_text(f'[plant]\na = -123.0\nb = 0.69\n\n[identification]\nsource = "https://h/run.mcap?{QUERY}"\n')
    out = tmp_path / "est.mcap"
    r = cli("replay", log, "--model", model, "--estimator", "uio", "-o", out, "-q", "--json")
    assert r.code == 0, r.err
    _no_secret(r.out, r.err, out.read_bytes().decode("latin-1"))
    with LogReader(out) as reader:
        assert "https://h/run.mcap?<redacted>" in reader.metadata["servo_uio"]["model"]
