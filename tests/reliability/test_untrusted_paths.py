"""Untrusted names (issue 21; docs/errors.md, "Untrusted bags and names"): a rosbag2 bag's
``metadata.yaml`` is read like a tar archive under PEP 706's ``data`` filter (bounded size, no
YAML aliases, no file outside the bag); every file a log is read from is an input that no
output may replace, ``--force`` or not; ``{stem}``/``{parent}`` are filled from safe names, in
one pass, and a pattern is a pattern for one log too."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time

import pytest
from reliability_helpers import ROOT, cli, one_line_error

from servo_cli.common import storage
from servo_cli.common.errors import ServoCliError
from servo_cli.log.errors import LogFormatError
from servo_cli.log.rosbag2 import MAX_METADATA_BYTES, input_files, log_files
from servo_cli.replay.many import expand_logs, fill_pattern, output_paths

META = "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  relative_file_paths: {files}\n"


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    path = tmp_path_factory.mktemp("sim") / "run.mcap"
    r = cli("simulate", "--duration", "0.02", "-q", "-o", path)
    assert r.code == 0, r.err
    return path


def make_bag(folder, sim, files=("bag_0.mcap",), meta=None):
    folder.mkdir(parents=True, exist_ok=True)
    for name in files:
        if "/" not in name and not name.startswith(".."):
            shutil.copy(sim, folder / name)
    (folder / "metadata.yaml").write_text(meta if meta is not None else META.format(files=list(files)))
    return folder


def billion_laughs(levels: int = 10, where: str = "storage_identifier") -> str:
    """The classic: 10 levels of 9 aliases each, 9**10 (3.5e9) strings once expanded, in 600 bytes,
    as the bag's ``storage_identifier`` (which the old reader's error message expanded), or
    under another key (``where``; harmless to the old reader, which then read the bag)."""
    lines = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels)]
    lines.append(f"rosbag2_bagfile_information: {{{where}: *a{levels - 1}, storage_identifier: mcap, "
                 "relative_file_paths: [bag_0.mcap]}" if where != "storage_identifier" else
                 f"rosbag2_bagfile_information: {{storage_identifier: *a{levels - 1}, relative_file_paths: [bag_0.mcap]}}")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ metadata.yaml


def test_billion_laughs_is_one_line_fast_and_small(sim, tmp_path):
    """Was: 30 s, 1.3 GB, then a MemoryError traceback (the alias tree expanded in repr). Now the
    first anchor is refused. Run as its own process, its address space capped at 2 GB so a
    regression fails here (MemoryError) rather than exhausting the machine; its peak RSS and
    time are measured."""
    bag = make_bag(tmp_path / "lol", sim, meta=billion_laughs())
    assert os.path.getsize(bag / "metadata.yaml") < 1000

    def cap():
        import resource

        resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))

    # the peak of this process's own memory: VmHWM is reset at exec, unlike ru_maxrss, which
    # keeps the forked parent's (pytest's) resident size
    code = ("import sys\n"
            "from servo_cli.cli.app import main\n"
            "code = main(['info', sys.argv[1]])\n"
            "hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM:')][0].split()[1]\n"
            "print(hwm)\n"
            "sys.exit(code)\n")
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-c", code, str(bag)], capture_output=True, text=True, timeout=60,
                       cwd=tempfile.gettempdir(), preexec_fn=cap, env={**os.environ, "PYTHONPATH": str(ROOT)})
    elapsed = time.monotonic() - t0
    assert p.returncode == 1, (p.returncode, elapsed, p.stdout, p.stderr[-2000:])
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    assert lines[0].startswith(f"error: {bag}: metadata.yaml is not readable YAML: line 1: anchor &a0"), p.stderr
    peak_mb = int(p.stdout.split()[-1]) / 1024
    # before: 30 s and 1.3 GB (then a MemoryError); the process's start-up alone is about 1 s
    # and 45 MB
    assert elapsed < 15 and peak_mb < 300, (elapsed, peak_mb, p.stderr)


def test_billion_laughs_in_process_memory(sim, tmp_path):
    """The reader itself: the refusal costs nothing (tracemalloc peak under 4 MB). The bomb sits
    under a key the reader ignores, so that a regression fails this test (no error) instead of
    expanding 3.5e9 strings in the test process."""
    import tracemalloc

    bag = make_bag(tmp_path / "lol", sim, meta=billion_laughs(where="x"))
    import yaml  # noqa: F401 - imported before the count starts

    tracemalloc.start()
    try:
        with pytest.raises(LogFormatError, match="aliases and anchors are not allowed"):
            log_files(bag)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 4 << 20, peak


@pytest.mark.parametrize("doc, message", [
    ("x: &a [1]\nrosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: [bag_0.mcap]}\n",
     "line 1: anchor &a: aliases and anchors are not allowed"),
    ("rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: [bag_0.mcap], x: *a}\n",
     "not readable YAML"),  # an alias without its anchor: the composer's own error
    ("rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: [bag_0.mcap], x: "
     + "[" * 100000 + "]" * 100000 + "}\n", "nested more than 64 levels deep"),
])
def test_metadata_yaml_without_aliases_or_deep_nesting(sim, tmp_path, doc, message):
    bag = make_bag(tmp_path / "b", sim, meta=doc)
    one_line_error(cli("info", bag), f"{bag}: metadata.yaml", message)


def test_metadata_yaml_size_is_bounded(sim, tmp_path):
    meta = META.format(files=["bag_0.mcap"])
    bag = make_bag(tmp_path / "big", sim, meta=meta + ("#" * 99 + "\n") * (MAX_METADATA_BYTES // 100 + 1))
    one_line_error(cli("info", bag), f"{bag}: metadata.yaml is larger than {MAX_METADATA_BYTES} bytes")
    # just under the bound still reads
    make_bag(bag, sim, meta=meta + ("#" * 99 + "\n") * ((MAX_METADATA_BYTES - len(meta)) // 100))
    assert os.path.getsize(bag / "metadata.yaml") <= MAX_METADATA_BYTES
    assert cli("info", bag).code == 0


# ------------------------------------------------------------------ files outside the bag


@pytest.mark.parametrize("rel, why", [
    ("../run.mcap", "a path with '..'"),
    ("sub/../bag_0.mcap", "a path with '..'"),
    ("ABS", "an absolute path"),
    ("link.mcap", "a link that resolves outside the bag"),
    ("", "the bag's directory itself"),
    ("./", "the bag's directory itself"),
])
def test_relative_file_paths_stay_inside_the_bag(sim, tmp_path, rel, why):
    outside = tmp_path / "run.mcap"
    shutil.copy(sim, outside)
    bag = make_bag(tmp_path / "bag", sim)
    if rel == "ABS":
        rel = str(outside)
    (bag / "link.mcap").symlink_to(outside)
    (bag / "metadata.yaml").write_text(META.format(files=[rel]))
    before = outside.read_bytes()
    one_line_error(cli("info", bag), f"{bag}: metadata.yaml lists {rel!r}", why)
    # the probe: the file outside was read, then replaced by replay -o OUTSIDE --force
    one_line_error(cli("replay", bag, "-q", "--estimator", "eso", "-o", outside, "--force"), why)
    assert outside.read_bytes() == before


def test_bag_links_inside_are_fine_and_outside_refused_without_metadata(sim, tmp_path):
    bag = make_bag(tmp_path / "ok", sim)
    (bag / "alias.mcap").symlink_to(bag / "bag_0.mcap")
    (bag / "metadata.yaml").write_text(META.format(files=["alias.mcap"]))
    assert log_files(bag) == [str(bag / "alias.mcap")]
    bare = tmp_path / "bare"
    bare.mkdir()
    (bare / "a.mcap").symlink_to(sim)
    one_line_error(cli("info", bare), f"{bare}: the bag holds 'a.mcap', a link that resolves outside the bag")
    linked = make_bag(tmp_path / "mlink", sim, meta="")
    (linked / "metadata.yaml").unlink()
    (linked / "metadata.yaml").symlink_to(bag / "metadata.yaml")
    one_line_error(cli("info", linked), f"{linked}: metadata.yaml is a link that resolves outside the bag")


# ------------------------------------------------------------------ a bag's files are inputs


def test_a_bags_files_are_inputs(sim, tmp_path):
    """Was: ``replay BAG -o BAG/bag_0.mcap --force`` replaced the recording."""
    bag = make_bag(tmp_path / "bag", sim, files=("bag_0.mcap", "bag_1.mcap"))
    assert input_files(bag) == [str(bag / n) for n in ("metadata.yaml", "bag_0.mcap", "bag_1.mcap")]
    before = {n: (bag / n).read_bytes() for n in os.listdir(bag)}
    link = tmp_path / "link"
    link.symlink_to(bag)
    for out in (bag / "bag_0.mcap", bag / "bag_1.mcap", bag / "new.csv",
                link / "bag_0.mcap", f"file://{bag}/bag_0.mcap"):
        for force in ((), ("--force",)):
            one_line_error(cli("replay", bag, "-q", "--estimator", "eso", "-o", out, *force),
                           f"{out}: refusing to write inside the input bag {bag}")
    with pytest.raises(ServoCliError, match="metadata.yaml: refusing to write inside the input bag"):
        storage.check_not_input(str(bag / "metadata.yaml"), [str(bag)])
    # through a link to the bag, and in a many-log run (-o pattern, --summary)
    one_line_error(cli("replay", link, "-q", "--estimator", "eso", "-o", bag / "bag_0.mcap", "--force"),
                   "refusing to write inside the input bag")
    one_line_error(cli("replay", bag, sim, "-q", "--estimator", "eso", "--backend", "serial", "-o",
                       str(bag / "{stem}.csv"), "--force"), "refusing to write inside the input bag")
    one_line_error(cli("replay", bag, sim, "-q", "--estimator", "eso", "--backend", "serial",
                       "--summary", bag / "bag_1.mcap.csv", "--force"), "refusing to write inside the input bag")
    one_line_error(cli("identify", bag, "-q", "-o", bag / "model.toml", "--force"),
                   "refusing to write inside the input bag")
    assert {n: (bag / n).read_bytes() for n in os.listdir(bag)} == before
    # next to the bag is fine
    assert cli("replay", bag, "-q", "--estimator", "eso", "-o", tmp_path / "est.csv").code == 0


def test_input_names_are_normalised(sim, tmp_path):
    link = tmp_path / "l.mcap"
    link.symlink_to(sim)
    for a, b in ((str(sim), f"file://{sim}"), (str(link), str(sim)), ("s3a://b/runs/x.mcap", "s3://b/runs/x.mcap"),
                 ("s3n://b/runs/x.mcap", "s3://b/runs/x.mcap"), ("s3://b/runs//x.mcap", "s3://b/runs/x.mcap"),
                 ("s3://b/runs/", "s3://b/runs"), ("gcs://b/x", "gs://b/x")):
        assert storage.same_file(a, b), (a, b)
        assert storage.input_conflict(b, [a]) is not None
    assert not storage.same_file("s3://b/x#1.mcap", "s3://b/x.mcap")  # '#' is part of a key
    assert not storage.same_file("s3://b/x.mcap", "gs://b/x.mcap")
    with pytest.raises(ServoCliError, match=f"s3://b/x.mcap: refusing to overwrite the input file s3a://b/x.mcap"):
        storage.check_not_input("s3://b/x.mcap", ["s3a://b/x.mcap"])
    one_line_error(cli("replay", sim, "-q", "--estimator", "eso", "-o", f"file://{sim}", "--force"),
                   f"file://{sim}: refusing to overwrite the input file {sim}")


# ------------------------------------------------------------------ {stem} and {parent}


def test_safe_names():
    assert storage.safe_name("..") == "__" and storage.safe_name(".") == "_" and storage.safe_name("") == "_"
    assert storage.safe_name("a/b\\c\nd\x1be\x7f") == "a_b_c_d_e_" and storage.safe_name("..x") == "..x"
    assert storage.parent("s3://b/runs/../x.mcap") == "__" and storage.stem("s3://b/runs/..") == "__"
    assert storage.stem("s3://b/runs/a\nb.mcap") == "a_b"


def test_dotdot_key_stays_in_the_output_folder(tmp_path):
    """Was: an S3 key ``runs/../x.mcap`` made ``{parent}`` ``..``: the output left ``est/``."""
    est = tmp_path / "est"
    out = fill_pattern(str(est / "{parent}" / "{stem}.csv"), "s3://b/runs/../x.mcap")
    assert out == str(est / "__" / "x.csv")
    assert os.path.commonpath([str(est), os.path.normpath(out)]) == str(est)
    assert output_paths("memory://out/day={parent}/{stem}.csv", ["s3://b/../../x.mcap", "s3://b/a/../y.mcap"],
                        force=True) == ["memory://out/day=__/x.csv", "memory://out/day=__/y.csv"]


def test_parent_in_a_stem_is_not_substituted_again(sim, tmp_path):
    runs = tmp_path / "day1"
    runs.mkdir()
    odd = runs / "{parent}.mcap"
    shutil.copy(sim, odd)
    assert fill_pattern("est/{parent}-{stem}.csv", str(odd)) == "est/day1-{parent}.csv"
    assert fill_pattern("est/{stem}.csv", "s3://b/{stem}/{parent}.mcap") == "est/{parent}.csv"
    r = cli("replay", odd, "-q", "--estimator", "eso", "-o", str(tmp_path / "{parent}-{stem}.csv"))
    assert r.code == 0, r.err
    assert (tmp_path / "day1-{parent}.csv").is_file()


def test_hash_and_question_mark_in_a_key_keep_the_stem():
    """Was: ``s3://b/runs/a#1.mcap`` had the stem ``a`` (``#`` taken as a URL fragment)."""
    assert storage.stem("s3://b/runs/a#1.mcap") == "a#1" and storage.parent("s3://b/runs#2/a#1.mcap") == "runs#2"
    assert storage.stem("s3://b/runs/a?x=1.mcap") == "a?x=1"
    assert storage.stem("s3://b/runs/a.v1.mcap?versionId=x.y") == "a.v1"  # s3fs: a version, not the key
    assert storage.same_file("s3://b/a.mcap?versionId=3", "s3a://b/a.mcap")  # writing replaces the latest
    assert storage.stem("https://host/runs/a.mcap?sig=1#frag") == "a"  # http: a query and a fragment
    outs = output_paths("memory://est/{stem}.csv", ["s3://b/a#1.mcap", "s3://b/a#2.mcap"], force=True)
    assert outs == ["memory://est/a#1.csv", "memory://est/a#2.csv"]


def test_a_glob_matching_one_log_keeps_the_pattern(sim, tmp_path):
    """Was: ``replay 'runs/*.mcap' -o 'est/{stem}.csv'`` with one match wrote ``est/{stem}.csv``."""
    runs, est = tmp_path / "runs", tmp_path / "est"
    runs.mkdir()
    est.mkdir()
    shutil.copy(sim, runs / "only.mcap")
    assert expand_logs([str(runs / "*.mcap")]) == [str(runs / "only.mcap")]
    r = cli("replay", runs / "*.mcap", "-q", "--estimator", "eso", "-o", str(est / "{parent}-{stem}.csv"))
    assert r.code == 0, r.err
    assert os.listdir(est) == ["runs-only.csv"]
    r = cli("identify", runs / "*.mcap", "-q", "-o", str(est / "{stem}.toml"))
    assert r.code == 0, r.err
    assert sorted(os.listdir(est)) == ["only.toml", "runs-only.csv"]
    assert not (est / "{stem}.toml").exists()
