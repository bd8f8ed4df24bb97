#!/usr/bin/env bash
# Idempotent set-up on a fresh machine:
#   - system FFmpeg (for torchcodec; PyAV works without it);
#   - .venv/: the current LeRobot, 0.7.1 on Python 3.12 (0.4.4 on Python 3.11 where there is no 3.12);
#   - .venv-lerobot-0.6/: LeRobot 0.6.1 on Python 3.12, and .venv-lerobot-0.4/: LeRobot 0.4.4 on
#     Python 3.11, beside a 0.7.1 .venv/ (`make test` runs the whole suite in .venv/ and the part a
#     LeRobot release can change in these);
#   - .venv-olah/: olah, the local Hub mirror of the Hub round-trip tests.
# Each project venv gets this package editable with its dev extra, the env plugin (envs/), and the robot
# and teleoperator plugins (robot/, teleoperator/), its LeRobot pinned exactly. The ROS 2 wheels (the
# plugins' `ros` extra) go into the venvs of LeRobot 0.7 and 0.6, where the robot is supported; the
# LeRobot 0.4.4 venv has none, which tests the package without ROS (its robot tests skip).
# The venvs install side by side (their downloads overlap), each logging to <venv>.setup.log.
# Interpreters: $DVRK_PYTHON312 / $DVRK_PYTHON311, else python3.12 / python3.11 on PATH, pyenv's
# versions, /usr/local/bin, /usr/bin. Under CI (CI=true) a missing interpreter is an error.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

LEROBOT_CURRENT=0.7.1   # on Python 3.12
LEROBOT_PREVIOUS=0.6.1  # on Python 3.12
LEROBOT_PY311=0.4.4     # the newest LeRobot for Python 3.11
PREVIOUS_VENV=.venv-lerobot-0.6
PY311_VENV=.venv-lerobot-0.4

fail() {
    echo "setup: error: $*" >&2
    exit 1
}

if ! command -v ffmpeg >/dev/null 2>&1; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        (apt-get install -y -qq ffmpeg >/dev/null 2>&1 || { apt-get update -qq && apt-get install -y -qq ffmpeg; }) \
            || echo "warning: could not install ffmpeg; torchcodec will not load, PyAV is used instead"
    else
        echo "note: no system ffmpeg and no root/apt: torchcodec will not load, PyAV is used instead"
    fi
fi

# A Python X.Y interpreter that can make venvs (Debian's python3.Y needs python3.Y-venv for that):
# prints its path; returns 1 when there is none, 2 when the one named by an override is not one.
find_python() {
    local minor="$1" override="$2" candidate
    local candidates=()
    if [ -n "$override" ]; then
        candidates=("$override")
    else
        candidates=("python$minor")
        local pyenv_root="${PYENV_ROOT:-$HOME/.pyenv}"
        if [ -d "$pyenv_root/versions" ]; then
            # Newest patch release first.
            while IFS= read -r candidate; do candidates+=("$candidate"); done < <(
                ls -d "$pyenv_root/versions/$minor".*/bin/python"$minor" 2>/dev/null | sort -V -r
            )
        fi
        candidates+=("/usr/local/bin/python$minor" "/usr/bin/python$minor")
    fi
    for candidate in "${candidates[@]}"; do
        if "$candidate" -c "import sys, ensurepip, venv; sys.exit(sys.version_info[:2] != tuple(map(int, '$minor'.split('.'))))" \
            >/dev/null 2>&1; then
            "$candidate" -c "import sys; print(sys.executable)"
            return 0
        fi
    done
    if [ -n "$override" ]; then
        echo "setup: error: $override is not a Python $minor that can make venvs" >&2
        return 2
    fi
    return 1
}

# make_venv DIR PYTHON LEROBOT_VERSION EXTRAS ROS: DIR on PYTHON's version with that LeRobot (and those
# of its extras) and this package, with the ROS 2 wheels if ROS is "ros".
make_venv() {
    local dir="$1" python="$2" lerobot="$3" extras="$4" ros="$5"
    local want have plugins=(-e robot -e teleoperator)
    [ "$ros" = ros ] && plugins=(-e "robot[ros]" -e "teleoperator[ros]")
    want="$("$python" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"
    if [ -x "$dir/bin/python" ]; then
        have="$("$dir/bin/python" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null || echo broken)"
        if [ "$have" != "$want" ]; then
            echo "setup: $dir has Python $have, LeRobot $lerobot wants $want: recreating it"
            rm -rf "$dir"
        fi
    fi
    [ -x "$dir/bin/python" ] || "$python" -m venv "$dir" || fail "could not create $dir with $python"
    # Skip the installs when neither the pyproject files nor this script changed since the last
    # successful run and the venv still imports this checkout's packages.
    local stamp="$dir/.dvrk-setup" key
    key="$lerobot[$extras] $ros $(cat pyproject.toml envs/pyproject.toml robot/pyproject.toml teleoperator/pyproject.toml \
        scripts/setup.sh | sha1sum | cut -c1-16) $(pwd)"
    if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$key" ] \
        && "$dir/bin/python" -c "import lerobot_dvrk, lerobot_env_dvrk, lerobot_robot_dvrk, sys; sys.exit(not lerobot_dvrk.__file__.startswith('$(pwd)/'))" 2>/dev/null; then
        echo "setup: $dir up to date (LeRobot $lerobot, Python $want)"
        return 0
    fi
    rm -f "$stamp"
    echo "setup: installing LeRobot $lerobot and this package into $dir (Python $want; log: $dir.setup.log)"
    {
        "$dir/bin/python" -m pip install --quiet --upgrade pip \
            && "$dir/bin/python" -m pip install --quiet -e ".[dev,distributed]" -e envs "${plugins[@]}" \
                "lerobot[$extras]==$lerobot"
    } >"$dir.setup.log" 2>&1 || fail "pip install failed in $dir (the end of $dir.setup.log:
$(tail -n 20 "$dir.setup.log"))"
    local installed
    installed="$("$dir/bin/python" -c 'import importlib.metadata as m; print(m.version("lerobot"))')"
    [ "$installed" = "$lerobot" ] || fail "$dir has LeRobot $installed, expected $lerobot"
    echo "$key" >"$stamp"
}

python312="$(find_python 3.12 "${DVRK_PYTHON312:-}")" || [ $? = 1 ] || exit 1
python311="$(find_python 3.11 "${DVRK_PYTHON311:-}")" || [ $? = 1 ] || exit 1
if [ -n "${CI:-}" ]; then
    [ -n "$python312" ] || fail "CI needs Python 3.12 (LeRobot $LEROBOT_CURRENT and $LEROBOT_PREVIOUS): none found"
    [ -n "$python311" ] || fail "CI needs Python 3.11 (LeRobot $LEROBOT_PY311): none found"
fi

# dir|python|lerobot|extras|ros for each venv to make. The viewer (LeRobot's viz extra) is tested in .venv/;
# Diffusion Policy needs diffusers: the `diffusion` extra from LeRobot 0.6 on, a core dependency of 0.4.4.
plans=()
if [ -n "$python312" ]; then
    plans+=(".venv|$python312|$LEROBOT_CURRENT|training,viz,diffusion|ros" "$PREVIOUS_VENV|$python312|$LEROBOT_PREVIOUS|training,diffusion|ros")
    [ -n "$python311" ] && plans+=("$PY311_VENV|$python311|$LEROBOT_PY311|training|no-ros") \
        || echo "warning: no Python 3.11: $PY311_VENV/ (LeRobot $LEROBOT_PY311) not made"
elif [ -n "$python311" ]; then
    echo "note: no Python 3.12 found: .venv/ gets LeRobot $LEROBOT_PY311 on Python 3.11" \
        "(LeRobot $LEROBOT_CURRENT needs Python 3.12; set DVRK_PYTHON312 to use one)"
    plans+=(".venv|$python311|$LEROBOT_PY311|training|ros")
else
    fail "neither Python 3.12 nor Python 3.11 found (set DVRK_PYTHON312 or DVRK_PYTHON311)"
fi

pids=()
for plan in "${plans[@]}"; do
    IFS="|" read -r dir python lerobot extras ros <<<"$plan"
    make_venv "$dir" "$python" "$lerobot" "$extras" "$ros" &
    pids+=($!)
done
status=0
for pid in "${pids[@]}"; do wait "$pid" || status=1; done
[ $status = 0 ] || fail "a venv could not be set up (above)"

bash tests/helpers/hub/setup_olah.sh || fail "olah venv set-up failed"
made=()
for plan in "${plans[@]}"; do
    IFS="|" read -r dir python lerobot extras _ <<<"$plan"
    made+=("$dir/: LeRobot $lerobot on Python $("$python" -c 'import platform; print(platform.python_version())')")
done
echo "set-up done: $(IFS=";"; echo "${made[*]}" | sed 's/;/; /g')"
