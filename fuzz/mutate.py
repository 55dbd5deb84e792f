"""Fallback fuzzer: a seeded random-mutation loop over the same harness as the atheris targets.

Used where atheris is not installed (no wheel for the platform or Python version). Not
coverage-guided, but structure-aware where it matters: besides bit flips, byte and block
edits, it overwrites 1, 2, 4 and 8-byte little-endian fields with boundary values (the MCAP
lengths, offsets, counts and CRCs), and splices corpus files. Deterministic for a given
``--seed`` and ``--runs``.

    python fuzz/mutate.py log CORPUS_DIR [--seconds S] [--runs N] [--seed K] [--artifacts DIR]
    python fuzz/mutate.py field_path CORPUS_DIR ...

Exit status 1 if an input broke the contract (saved as ``DIR/crash-<sha1>``), else 0.
"""
from __future__ import annotations

import argparse
import hashlib
import random
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from harness import Finding, check_field_path, check_log_bytes  # noqa: E402

_INTERESTING = (0, 1, 2, 7, 8, 9, 0x7F, 0x80, 0xFF, 0x100, 0x7FFF, 0xFFFF, 0x7FFFFFFF, 0xFFFFFFFF,
                2**32, 2**62, 2**63 - 1, 2**63, 2**64 - 1)
_PATH_TOKENS = (".", "[", "]", "-", "0", "1", "9" * 30, "-1", "a", "_x", " ", "\t", "\n", "[0]", ".b",
                "\u0663", "\u00e9", "\x00", "[-0]", "[" + "9" * 5000 + "]", "a" * 300, "..", "]]", "[[")


def _mutate_bytes(data: bytearray, rng: random.Random, corpus: list[bytes]) -> bytearray:
    n = len(data)
    op = rng.randrange(9)
    if n == 0:
        return bytearray(rng.randbytes(rng.randrange(1, 64)))
    if op == 0:  # flip one bit
        i = rng.randrange(n)
        data[i] ^= 1 << rng.randrange(8)
    elif op == 1:  # a random or boundary byte
        data[rng.randrange(n)] = rng.choice((0, 0xFF, 0x7F, 0x80, rng.randrange(256)))
    elif op in (2, 3):  # a little-endian field set to a boundary value (lengths, offsets)
        size = rng.choice((1, 2, 4, 8))
        if n >= size:
            i = rng.randrange(n - size + 1)
            value = rng.choice(_INTERESTING) & ((1 << (8 * size)) - 1)
            if rng.random() < 0.3:  # or nudged from what is there
                old = int.from_bytes(data[i : i + size], "little")
                value = (old + rng.choice((-1, 1, -8, 8, n, -n))) % (1 << (8 * size))
            data[i : i + size] = value.to_bytes(size, "little")
    elif op == 4:  # delete a block
        i = rng.randrange(n)
        del data[i : i + rng.randrange(1, max(2, n // 8))]
    elif op == 5:  # insert random bytes
        i = rng.randrange(n + 1)
        data[i:i] = rng.randbytes(rng.randrange(1, 32))
    elif op == 6:  # duplicate a block
        i = rng.randrange(n)
        j = min(n, i + rng.randrange(1, 256))
        k = rng.randrange(n + 1)
        data[k:k] = data[i:j]
    elif op == 7:  # truncate
        del data[rng.randrange(n) :]
    else:  # splice with another corpus file
        other = rng.choice(corpus)
        if other:
            i, j = rng.randrange(n + 1), rng.randrange(len(other) + 1)
            data = data[:i] + other[j:]
    return data


def _mutate_path(data: bytearray, rng: random.Random, corpus: list[bytes]) -> bytearray:
    if rng.random() < 0.5:
        text = data.decode("utf-8", errors="replace")
        i = rng.randrange(len(text) + 1)
        if rng.random() < 0.7:
            text = text[:i] + rng.choice(_PATH_TOKENS) + text[i:]
        else:
            text = text[:i] + text[i + rng.randrange(1, 4) :]
        return bytearray(text.encode("utf-8", errors="surrogatepass"))
    return _mutate_bytes(data, rng, corpus)


def fuzz(kind: str, corpus_dir: Path, *, seconds: float, runs: int, seed: int, artifacts: Path) -> int:
    check = check_log_bytes if kind == "log" else check_field_path
    mutate = _mutate_bytes if kind == "log" else _mutate_path
    corpus = [p.read_bytes() for p in sorted(corpus_dir.iterdir()) if p.is_file()]
    if not corpus:
        print(f"mutate: no corpus files in {corpus_dir}", file=sys.stderr)
        return 2
    rng = random.Random(seed)
    findings: dict[str, str] = {}
    start = time.monotonic()
    done = 0
    pending = list(corpus)  # the seeds themselves first
    while done < runs and time.monotonic() - start < seconds:
        if pending:
            data = bytearray(pending.pop(0))
        else:
            data = bytearray(rng.choice(corpus))
            for _ in range(rng.choice((1, 1, 1, 2, 3, 5))):
                data = mutate(data, rng, corpus)
        done += 1
        try:
            check(bytes(data))
        except Finding as exc:
            digest = hashlib.sha1(bytes(data)).hexdigest()
            if str(exc) not in findings.values():
                artifacts.mkdir(parents=True, exist_ok=True)
                (artifacts / f"crash-{digest}").write_bytes(bytes(data))
                if len(set(findings.values())) < 20:  # the first 20 distinct ones are printed
                    print(f"FINDING {artifacts / f'crash-{digest}'}: {str(exc)[:300]}", file=sys.stderr)
            findings[digest] = str(exc)
    rate = done / max(time.monotonic() - start, 1e-9)
    print(f"mutate {kind}: {done} inputs in {time.monotonic() - start:.1f} s ({rate:.0f}/s), "
          f"seed {seed}, {len(set(findings.values()))} distinct findings")
    return 1 if findings else 0


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("kind", choices=("log", "field_path"))
    ap.add_argument("corpus", type=Path)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--runs", type=int, default=10**9)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--artifacts", type=Path, default=Path("build/fuzz/artifacts"))
    args = ap.parse_args(argv)
    return fuzz(args.kind, args.corpus, seconds=args.seconds, runs=args.runs, seed=args.seed,
                artifacts=args.artifacts)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
