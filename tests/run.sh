#!/usr/bin/env bash
# Runs each cmocka test binary given on the command line, each with a time
# limit, and prints one total line at the end: "tests: N passed, N failed, N skipped".
# Exit status 1 if any test failed or any binary crashed or timed out.
set -u
limit=${SW_TEST_TIMEOUT:-600}
passed=0 failed=0 skipped=0 broken=""
if [ "$#" -eq 0 ]; then
  echo "run.sh: no test binaries given" >&2
  exit 2
fi
for t in "$@"; do
  name=$(basename "$t")
  echo "== $name"
  out=$(mktemp)
  timeout "$limit" "$t" 2>&1 | tee "$out"
  rc=${PIPESTATUS[0]}
  p=$(sed -n 's/^\[  PASSED  \] \([0-9]*\) test.*/\1/p' "$out" | tail -1)
  f=$(sed -n 's/^\[  FAILED  \] \([0-9]*\) test.*/\1/p' "$out" | tail -1)
  s=$(sed -n 's/^\[  SKIPPED \] \([0-9]*\) test.*/\1/p' "$out" | tail -1)
  rm -f "$out"
  passed=$((passed + ${p:-0})); failed=$((failed + ${f:-0})); skipped=$((skipped + ${s:-0}))
  if [ "$rc" -ne 0 ] && [ -z "$f" ]; then
    broken="$broken $name(exit $rc)"
    failed=$((failed + 1))
  fi
done
[ -n "$broken" ] && echo "crashed or timed out:$broken"
echo "tests: $passed passed, $failed failed, $skipped skipped"
[ "$failed" -eq 0 ]
