#!/usr/bin/env bash
# `make test`: lint once, then every suite at the same time, each run naming its LeRobot and Python:
#   - .venv/ (the current LeRobot): the whole suite, as two pytest processes over two halves of tests/
#     ($PRIMARY_HALVES), the cross-version tests against each other venv;
#   - .venv-lerobot-0.6/ and .venv-lerobot-0.4/, where the set-up made them: what a LeRobot release can
#     change, i.e. the tests of the parts that use LeRobot ($RELEASE_TESTS), but the slow end-to-end ones,
#     plus those marked every_release.
# The suites run side by side because much of their time is spent waiting (the simulated dVRK plays at the
# dataset's 25 Hz, subprocesses start up): on two cores, one after another leaves a core idle. Each suite
# logs to <name>.test.log, printed when all are done; any failure fails the command.
# `scripts/test.sh --fast` is `make test-fast`: the suite without the slow tests, on the primary venv only
# (its two halves side by side).
# Usage: scripts/test.sh [--fast] [pytest arguments]   ($DVRK_VENV overrides the default venv;
# $DVRK_OTHER_VENVS, space-separated, the others). Pytest arguments choose the tests: one suite a venv then.
set -uo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

fast=0
if [ "${1:-}" = --fast ]; then
    fast=1
    shift
fi
primary="${DVRK_VENV:-.venv}"
read -r -a others <<<"${DVRK_OTHER_VENVS:-.venv-lerobot-0.6 .venv-lerobot-0.4}"
[ $fast = 1 ] && others=()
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

# 1 where the set-up installed the ROS 2 wheels into the venv (its stamp says "ros"): there the robot's
# safety tests against the sim must run, so a missing rclpy fails them instead of skipping them.
requires_ros() {
    [ "$(cut -d' ' -f2 "$1/.dvrk-setup" 2>/dev/null)" = ros ] && echo 1 || echo 0
}

describe() {
    "$1/bin/python" -c "import importlib.metadata as m, platform
print('LeRobot', m.version('lerobot'), 'on Python', platform.python_version())"
}

echo "== lint (ruff)"
lint=0
"$primary/bin/ruff" check . && "$primary/bin/ruff" format --check . || lint=1

# The two halves of the whole suite, about even in time (`--durations` in the logs says where it goes):
# tests/training is split between them, its reproduce runs in the first.
PRIMARY_HALVES=(
    "tests/robot tests/bags tests/env tests/evaluation tests/cli tests/training/test_reproduce.py"
    "tests/core tests/conversion tests/policies tests/training --ignore=tests/training/test_reproduce.py tests/hub"
)
# The tests of what LeRobot touches (the bags, the offline metrics and the CLI's argument handling do
# not depend on the release: they run in the whole suite only).
RELEASE_TESTS=(tests/core tests/conversion tests/policies tests/env tests/hub tests/training tests/robot)

# label, venv, DVRK_OTHER_PYTHONS, may-select-nothing (0/1), pytest arguments...: writes <label>.test.log
# and <label>.result.
run_suite() {
    local label="$1" venv="$2" pythons="$3" may_be_empty="$4" name start rc minutes
    shift 4
    {
        name="$(describe "$venv")" || { echo "FAILED  $label: $venv/bin/python does not run" >"$label.result"; return; }
        echo
        echo "== $label: $name ($venv/)"
        start=$SECONDS
        DVRK_OTHER_PYTHONS="$pythons" DVRK_REQUIRE_ROS="$(requires_ros "$venv")" \
            "$venv/bin/python" -m pytest -q -p no:cacheprovider -rs --durations=10 "$@"
        rc=$?
        minutes="$(( (SECONDS - start) / 60 ))m$(( (SECONDS - start) % 60 ))s"
        if [ $rc = 0 ] || { [ $rc = 5 ] && [ "$may_be_empty" = 1 ]; }; then  # 5: no test selected
            echo "passed  $label: $name ($venv/, $minutes)" >"$label.result"
        else
            echo "FAILED  $label: $name ($venv/, $minutes, pytest exit $rc)" >"$label.result"
        fi
    } >"$label.test.log" 2>&1
}

pythons=""
for venv in "${present[@]}"; do pythons="${pythons:+$pythons:}$(cd "$venv" && pwd)/bin/python"; done
primary_args=()
[ $fast = 1 ] && primary_args=(-m "not slow")

labels=() pids=()
start_suite() {  # run_suite's arguments: in the background
    labels+=("$1")
    run_suite "$@" &
    pids+=($!)
}
if [ $# -gt 0 ]; then  # arguments given: they choose the tests
    start_suite "$primary" "$primary" "$pythons" 0 "${primary_args[@]}" "$@"
    for venv in "${present[@]}"; do start_suite "$venv" "$venv" "" 1 -m "not slow or every_release" "$@"; done
else
    for i in "${!PRIMARY_HALVES[@]}"; do
        read -r -a half <<<"${PRIMARY_HALVES[$i]}"
        start_suite "$primary.half$((i + 1))" "$primary" "$pythons" 0 "${primary_args[@]}" "${half[@]}"
    done
    for venv in "${present[@]}"; do
        start_suite "$venv" "$venv" "" 0 -m "not slow or every_release" "${RELEASE_TESTS[@]}"
    done
fi
for pid in "${pids[@]}"; do wait "$pid"; done

status=$lint
results=()
for label in "${labels[@]}"; do
    cat "$label.test.log"
    if [ -f "$label.result" ]; then
        results+=("$(cat "$label.result")")
        grep -q '^passed' "$label.result" || status=1
        rm -f "$label.result"
    else
        results+=("FAILED  $label: did not run")
        status=1
    fi
done

echo
echo "== summary"
[ $lint = 0 ] && echo "passed  lint" || echo "FAILED  lint"
printf '%s\n' "${results[@]}"
[ ${#present[@]} = ${#others[@]} ] || echo "(not every suite ran: 'make setup' says which venvs it made)"
exit $status
