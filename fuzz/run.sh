#!/usr/bin/env bash
# Bounded fuzzing of the MCAP log reader and the field-path parser (docs/errors.md, "Fuzzing").
#
#   bash fuzz/run.sh [LOG_SECONDS] [PATH_SECONDS]      (defaults 18 and 5; CI: about 50 s in all)
#
# Seeds are written fresh (fuzz/seeds.py), then each target runs under atheris (libFuzzer,
# coverage-guided) when it is installed, and under the seeded random-mutation loop
# (fuzz/mutate.py) always, for the given time each. Any input that breaks the contract of
# fuzz/harness.py is saved in $SERVO_UIO_FUZZ_DIR/artifacts (default build/fuzz/artifacts) and
# the script exits 1. Deterministic seeds (-seed=1 / --seed 1); time-bounded, so the number of
# inputs tried depends on the machine.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
work=${SERVO_UIO_FUZZ_DIR:-$root/build/fuzz}
log_seconds=${1:-18}
path_seconds=${2:-5}
rm -rf "$work"
mkdir -p "$work/artifacts" "$work/corpus"
python "$root/fuzz/seeds.py" "$work/seeds"
status=0

if python -c "import atheris" 2>/dev/null; then
  for target in log field_path; do
    seconds=$log_seconds; script=fuzz_log_reader.py
    if [ "$target" = field_path ]; then seconds=$path_seconds; script=fuzz_field_path.py; fi
    cp -r "$work/seeds/$target" "$work/corpus/$target"
    if python "$root/fuzz/$script" "$work/corpus/$target" -seed=1 -max_total_time="$seconds" \
        -timeout=20 -rss_limit_mb=4096 -max_len=65536 -artifact_prefix="$work/artifacts/" \
        >"$work/atheris-$target.txt" 2>&1; then
      echo "atheris $target: $(grep -a '^Done ' "$work/atheris-$target.txt" | tail -1)," \
        "$(grep -a -o 'DONE.*cov: [0-9]*' "$work/atheris-$target.txt" | tail -1 | sed 's/DONE *//') edges, 0 findings"
    else
      status=1
      echo "atheris $target: FINDING (see $work/atheris-$target.txt)"
      grep -a -E -A3 'Uncaught Python exception|Finding|ERROR' "$work/atheris-$target.txt" | head -20 || true
    fi
  done
else
  echo "atheris is not installed (pip install atheris): the random-mutation loop only"
fi

python "$root/fuzz/mutate.py" log "$work/seeds/log" --seconds "$log_seconds" --seed 1 \
  --artifacts "$work/artifacts" || status=1
python "$root/fuzz/mutate.py" field_path "$work/seeds/field_path" --seconds "$path_seconds" --seed 1 \
  --artifacts "$work/artifacts" || status=1

if [ "$status" -ne 0 ]; then
  echo "fuzz: findings in $work/artifacts; reproduce one with:"
  echo "  python -c 'import sys; sys.path.insert(0, \"fuzz\"); import harness; harness.check_log_bytes(open(sys.argv[1], \"rb\").read())' FILE"
  echo "  (harness.check_field_path for a field path); fix it and add it to tests/reliability/test_fuzz_regressions.py"
fi
exit "$status"
