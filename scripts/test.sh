#!/usr/bin/env bash
# `make test`: lint once, then the test suite in each project venv, each run naming its LeRobot and Python:
#   - .venv/ (the current LeRobot): the whole suite, the cross-version tests against each other venv;
#   - .venv-lerobot-0.6/ and .venv-lerobot-0.4/, where the set-up made them: what a LeRobot release can
#     change, i.e. the tests of the parts that use LeRobot ($RELEASE_TESTS), but the slow end-to-end ones,
#     plus those marked every_release. These two run side by side (each is one pytest process, mostly on
#     one core), each into its log, printed when both are done.
# Every suite runs even when one fails; any failure fails the command.
# Usage: scripts/test.sh [pytest arguments]   ($DVRK_VENV overrides the default venv; $DVRK_OTHER_VENVS,
# space-separated, the others)
set -uo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

primary="${DVRK_VENV:-.venv}"
read -r -a others <<<"${DVRK_OTHER_VENVS:-.venv-lerobot-0.6 .venv-lerobot-0.4}"
[ -x "$primary/bin/python" ] || { echo "test: no $primary/ (run 'make setup')" >&2; exit 1; }
present=()
for venv in "${others[@]}"; do
    if [ -x "$venv/bin/python" ]; then
        present+=("$venv")
    elif [ -n "${CI:-}" ]; then
        echo "test: error: CI runs every suite, but there is no $venv/" >&2
        exit 1
    fi
done

describe() {
    "$1/bin/python" -c "import importlib.metadata as m, platform
print('LeRobot', m.version('lerobot'), 'on Python', platform.python_version())"
}

echo "== lint (ruff)"
lint=0
"$primary/bin/ruff" check . && "$primary/bin/ruff" format --check . || lint=1

# The tests of what LeRobot touches (the bags, the offline metrics and the CLI's argument handling do
# not depend on the release: they run in the whole suite only).
RELEASE_TESTS=(tests/core tests/conversion tests/policies tests/env tests/hub tests/training tests/robot)

results=()
status=$lint
run_suite() {  # venv, what, DVRK_OTHER_PYTHONS, pytest arguments...; its result line goes to $venv.result
    local venv="$1" what="$2" pythons="$3" name start rc minutes
    shift 3
    name="$(describe "$venv")" || { echo "test: $venv/bin/python does not run" >&2; return 1; }
    echo
    echo "== $what: $name ($venv/)"
    start=$SECONDS
    DVRK_OTHER_PYTHONS="$pythons" "$venv/bin/python" -m pytest -q -p no:cacheprovider -rs --durations=10 "$@"
    rc=$?
    minutes="$(( (SECONDS - start) / 60 ))m$(( (SECONDS - start) % 60 ))s"
    if [ $rc = 0 ]; then
        echo "passed  $what: $name ($venv/, $minutes)" >"$venv.result"
    else
        echo "FAILED  $what: $name ($venv/, $minutes, pytest exit $rc)" >"$venv.result"
    fi
}

pythons=""
for venv in "${present[@]}"; do pythons="${pythons:+$pythons:}$(cd "$venv" && pwd)/bin/python"; done
run_suite "$primary" "whole suite" "$pythons" "$@"
selection=("${RELEASE_TESTS[@]}")
[ $# -gt 0 ] && selection=()  # arguments given: they choose the tests
pids=()
for venv in "${present[@]}"; do
    run_suite "$venv" "release-sensitive part" "" -m "not slow or every_release" "$@" "${selection[@]}" \
        >"$venv.test.log" 2>&1 &
    pids+=($!)
done
for pid in "${pids[@]}"; do wait "$pid"; done
for venv in "${present[@]}"; do cat "$venv.test.log"; done
for venv in "$primary" "${present[@]}"; do
    if [ -f "$venv.result" ]; then
        results+=("$(cat "$venv.result")")
        grep -q '^passed' "$venv.result" || status=1
        rm -f "$venv.result"
    else
        results+=("FAILED  $venv/: did not run")
        status=1
    fi
done

echo
echo "== summary"
[ $lint = 0 ] && echo "passed  lint" || echo "FAILED  lint"
printf '%s\n' "${results[@]}"
[ ${#present[@]} = ${#others[@]} ] || echo "(not every suite ran: 'make setup' says which venvs it made)"
exit $status
