#!/usr/bin/env bash
# Developer entry point for marine_adaptive_control: set up, build, run, test.
#
#   bash scripts/dev.sh setup            venv + pinned deps (requirements.txt) + colcon build if stale
#   bash scripts/dev.sh build            force a colcon build (build/ install/ log/ at the repo top)
#   bash scripts/dev.sh run  [-- ARGS]   setup, then the main job: both paper examples over ROS 2 (ARGS to run_examples)
#   bash scripts/dev.sh test [ARGS]      setup, then `python -m pytest test ARGS`; exits with pytest's code
#   bash scripts/dev.sh test --fast [ARGS]   the same, only the offline unit tests (the inner loop, < 1 min)
#
# Run `bash scripts/dev.sh --help` for the environment variables.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

PKG=marine_adaptive_control
VENV="$ROOT/.venv"
REQUIREMENTS="$ROOT/requirements.txt"
DEPS_STAMP="$VENV/.dev-deps-stamp"      # hash of what was installed into .venv
BUILD_STAMP="$ROOT/build/.dev-build-stamp"  # touched after each successful colcon build
# Bump when the install recipe below changes in a way that needs a reinstall.
SETUP_RECIPE=1
# Most pytest-xdist workers `test` starts for the CPU-bound tests (more buy little); one more worker
# runs the DDS tests, which mostly wait (see test/conftest.py).
MAX_TEST_WORKERS=4
# `test --fast`: the tests that run no ROS node processes and take under a few seconds (markers: pytest.ini).
FAST_MARKERS="not dds and not lockstep and not slow"
# Inputs of the colcon build: any of them newer than BUILD_STAMP triggers a rebuild in `setup`.
BUILD_INPUTS=(setup.py setup.cfg package.xml resource config launch msg_defs "$PKG" marine_sim)

usage() {
    cat <<EOF
usage: bash scripts/dev.sh COMMAND [ARGS...]

commands:
  setup           create .venv and install the pins from requirements.txt (a no-op when done
                  already and requirements.txt is unchanged), then colcon-build the package if
                  any of its files changed since the last build
  build           colcon build now (build/, install/, log/ at the repo top) and check that colcon
                  sees an ament_python package
  run [-- ARGS]   setup, then the main job: the installed 'run_examples' (found the way
                  'ros2 run $PKG run_examples' finds it) runs both paper examples over DDS
                  with ideal and typical sensors into out/<example>/<sensors>/ (MCAP, summary.json,
                  PNGs; ARGS are passed to it), then
                  'reproduce' runs them offline into out/offline/ for comparison
  test [ARGS]     setup, then 'python -m pytest test ARGS' (e.g. 'test -x -k packaging'); when ARGS name
                  test files or folders, only those run (e.g. 'test test/test_frames.py')
                  the exit code is pytest's; runs on parallel workers (pytest-xdist: one per CPU, at
                  most $MAX_TEST_WORKERS, plus one for the DDS tests, which mostly wait) unless
                  DEV_TEST_WORKERS=1 or ARGS has -n, -p no:xdist, --pdb
  test --fast [ARGS]
                  the inner loop: only the offline unit tests, -m "$FAST_MARKERS"
                  (under a minute on 2 cores; one worker per CPU, no DDS worker), e.g. 'test --fast -x';
                  the markers (pytest.ini) are dds, lockstep, slow and offline; test/conftest.py
                  spreads the tests over the workers by them
  -h, --help      this text

modes:
  PyPI mode (default): .venv gets everything from PyPI, including ROS 2 Jazzy (rclpy and the
    message packages as ros-* wheels).
  System mode: when a ROS 2 Jazzy is sourced (ROS_DISTRO=jazzy and the chosen python imports
    rclpy), .venv is made with --system-site-packages and only the non-ROS pins are installed.
  A sourced ROS 2 other than Jazzy is refused (its rclpy would shadow the wheels).

environment:
  PYTHON        interpreter to build .venv from (3.10-3.13); default: python3 if it is 3.10-3.13,
                else the first of python3.13 ... python3.10 that runs
  DEV_VERBOSE=1 show pip's and colcon's full output
  DEV_TEST_WORKERS=N   pytest-xdist workers for 'test' (default: CPU count, at most $MAX_TEST_WORKERS, plus 1;
                       1: serial)
  ROS_AUTOMATIC_DISCOVERY_RANGE   exported as LOCALHOST unless already set
EOF
}

log() { printf '[dev.sh] %s\n' "$*" >&2; }
die() { printf '[dev.sh] error: %s\n' "$*" >&2; exit 1; }

# --- interpreter -----------------------------------------------------------------------------

# Print the real (non-venv) interpreter behind $1 if it runs and is CPython 3.10-3.13.
# A pyenv shim for a version that is not active fails to run, and so is skipped.
python_ok() {
    "$1" - <<'PY' 2>/dev/null
import sys
if not (3, 10) <= sys.version_info[:2] <= (3, 13):
    sys.exit(1)
# Inside a venv (e.g. this project's own, activated), use the interpreter it was made from.
print(getattr(sys, "_base_executable", None) or sys.executable)
PY
}

pick_python() {
    local cand resolved
    if [[ -n "${PYTHON:-}" ]]; then
        resolved="$(python_ok "$PYTHON")" ||
            die "PYTHON=$PYTHON does not run or is not Python 3.10-3.13"
        printf '%s\n' "$resolved"
        return
    fi
    for cand in python3 python3.13 python3.12 python3.11 python3.10; do
        command -v "$cand" >/dev/null 2>&1 || continue
        if resolved="$(python_ok "$cand")"; then
            printf '%s\n' "$resolved"
            return
        fi
    done
    die "no Python 3.10-3.13 found (tried python3, python3.13 ... python3.10); install one or set PYTHON=/path/to/python3.x"
}

# --- mode --------------------------------------------------------------------------------------

# Sets MODE to "system" (a sourced ROS 2 Jazzy provides rclpy) or "pypi".
detect_mode() {
    if [[ -z "${ROS_DISTRO:-}" ]]; then
        MODE=pypi
    elif [[ "$ROS_DISTRO" != jazzy ]]; then
        die "a ROS 2 '$ROS_DISTRO' environment is sourced, but this package targets Jazzy; use a shell with ROS 2 Jazzy sourced, or one with no ROS sourced (PyPI mode)"
    elif "$PY" -c 'import rclpy' >/dev/null 2>&1; then
        MODE=system
    else
        die "ROS_DISTRO=jazzy is set but $PY cannot import rclpy; set PYTHON to the interpreter ROS 2 Jazzy was built for (python3.12 on Ubuntu 24.04), or use a shell with no ROS sourced (PyPI mode)"
    fi
}

# --- setup -------------------------------------------------------------------------------------

# The requirements that this mode installs, one per line (system mode drops the ros-* wheels).
mode_requirements() {
    if [[ "$MODE" == system ]]; then
        grep -v -E '^[[:space:]]*ros-' "$REQUIREMENTS"
    else
        cat "$REQUIREMENTS"
    fi
}

# What the deps stamp holds: changes to any of it make `setup` reinstall.
deps_key() {
    {
        echo "recipe=$SETUP_RECIPE mode=$MODE"
        "$PY" -c 'import sys; print("python", sys.version.split()[0], sys.executable)'
        mode_requirements
    } | "$PY" -c 'import hashlib, sys; print(hashlib.sha256(sys.stdin.buffer.read()).hexdigest())'
}

# True if .venv exists, runs, has the same Python X.Y as $PY and the right system-site setting.
venv_compatible() {
    [[ -x "$VENV/bin/python" && -f "$VENV/pyvenv.cfg" ]] || return 1
    local want_sys=false have_sys want_ver have_ver
    [[ "$MODE" == system ]] && want_sys=true
    have_sys="$(sed -n 's/^include-system-site-packages *= *//p' "$VENV/pyvenv.cfg" | tr -d '[:space:]')"
    [[ "$have_sys" == "$want_sys" ]] || return 1
    want_ver="$("$PY" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"
    have_ver="$("$VENV/bin/python" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null)" || return 1
    [[ "$have_ver" == "$want_ver" ]]
}

pip_install() {
    local quiet=(-q)
    [[ "${DEV_VERBOSE:-0}" == 1 ]] && quiet=()
    PIP_NO_INPUT=1 PIP_DISABLE_PIP_VERSION_CHECK=1 \
        "$VENV/bin/python" -m pip install "${quiet[@]}" --progress-bar off "$@"
}

ensure_deps() {
    local key t0=$SECONDS reqs
    key="$(deps_key)"
    if [[ -f "$DEPS_STAMP" && "$(cat "$DEPS_STAMP")" == "$key" ]] && venv_compatible; then
        log "deps: up to date ($MODE mode, $("$VENV/bin/python" -V 2>&1))"
        return
    fi
    if [[ -e "$VENV" ]] && ! venv_compatible; then
        log "deps: .venv does not match ($MODE mode, $("$PY" -V 2>&1)); recreating it"
        rm -rf "$VENV" "$ROOT/build" "$ROOT/install" "$ROOT/log"
    fi
    if [[ ! -e "$VENV" ]]; then
        local venv_args=()
        [[ "$MODE" == system ]] && venv_args=(--system-site-packages)
        log "deps: creating .venv from $PY ($("$PY" -V 2>&1), $MODE mode)"
        "$PY" -m venv "${venv_args[@]}" "$VENV" ||
            die "could not create .venv with $PY -m venv (on Debian/Ubuntu: apt-get install python3-venv)"
    fi
    rm -f "$DEPS_STAMP"
    reqs="$VENV/.dev-requirements.txt"
    mode_requirements >"$reqs"
    log "deps: installing $(grep -c -E '^[[:space:]]*[A-Za-z]' "$reqs") requirement lines from requirements.txt ($MODE mode; about a minute the first time)"
    pip_install -r "$reqs" || die "pip install -r requirements.txt failed (see the errors above)"
    log "deps: checking imports"
    "$VENV/bin/python" -c 'import rclpy, std_msgs.msg, geometry_msgs.msg, nav_msgs.msg, sensor_msgs.msg, rosgraph_msgs.msg, ament_index_python, numpy, yaml, matplotlib, mcap, mcap_ros2, pytest, xdist, hypothesis, catkin_pkg, colcon_core' ||
        die "the installed environment cannot import its dependencies (see the traceback above)"
    printf '%s\n' "$key" >"$DEPS_STAMP"
    log "deps: done in $((SECONDS - t0)) s"
}

# Activate .venv and point the ament index at everything this package needs.
enter_env() {
    set +u  # activate and colcon's setup scripts read unset variables
    # shellcheck disable=SC1091
    source "$VENV/bin/activate"
    if [[ -f "$ROOT/install/setup.bash" ]]; then
        # shellcheck disable=SC1091
        source "$ROOT/install/setup.bash"
    fi
    set -u
    if [[ "$MODE" == pypi ]]; then
        # The ros-* wheels install share/<pkg> and the ament index under the venv prefix, but a
        # plain venv does not put that prefix on AMENT_PREFIX_PATH. Appended, after install/.
        case ":${AMENT_PREFIX_PATH:-}:" in
            *":$VENV:"*) ;;
            *) export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$VENV" ;;
        esac
    fi
    export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
    # Tells test/test_packaging.py that a missing install space is an error, not a skip.
    export MARINE_ADAPTIVE_CONTROL_DEV_ENV=1
}

# AMENT_PREFIX_PATH without the venv prefix: colcon warns about a prefix with no local_setup.*
# file, and only install/ needs to be chained into install/setup.bash.
ament_prefix_path_without_venv() {
    local IFS=: out=() p
    for p in ${AMENT_PREFIX_PATH:-}; do
        [[ -n "$p" && "$p" != "$VENV" ]] && out+=("$p")
    done
    printf '%s' "${out[*]}"
}

# Fail unless colcon identifies the repo root as an ament_python package.
check_colcon_type() {
    local listing
    listing="$("$VENV/bin/colcon" --log-base /dev/null list --base-paths "$ROOT")" ||
        die "colcon list failed"
    if grep -q -E "^${PKG}[[:space:]].*\(ros\.ament_python\)" <<<"$listing"; then
        return
    fi
    printf '%s\n' "$listing" >&2
    if grep -q -E "^${PKG}[[:space:]].*\(python\)" <<<"$listing"; then
        die "colcon sees $PKG as a plain (python) package, not (ros.ament_python): catkin_pkg rejected package.xml; run '.venv/bin/colcon --log-level debug list --base-paths .' to see why"
    fi
    die "colcon does not list $PKG as (ros.ament_python) (listing above)"
}

do_build() {
    local t0=$SECONDS
    check_colcon_type
    log "build: colcon build -> build/ install/ log/"
    local handlers=(--event-handlers desktop_notification- status-)
    [[ "${DEV_VERBOSE:-0}" == 1 ]] && handlers+=(console_direct+)
    rm -f "$BUILD_STAMP"
    AMENT_PREFIX_PATH="$(ament_prefix_path_without_venv)" \
        "$VENV/bin/colcon" build --base-paths "$ROOT" --build-base build --install-base install \
        "${handlers[@]}" || die "colcon build failed (logs under log/latest_build/)"
    [[ -x "$ROOT/install/$PKG/lib/$PKG/reproduce" ]] ||
        die "colcon build did not install lib/$PKG/reproduce (check setup.cfg and entry_points)"
    touch "$BUILD_STAMP"
    log "build: done in $((SECONDS - t0)) s"
}

build_is_stale() {
    [[ -f "$BUILD_STAMP" && -f "$ROOT/install/setup.bash" ]] || return 0
    [[ "$DEPS_STAMP" -nt "$BUILD_STAMP" ]] && return 0
    local inputs=() p
    for p in "${BUILD_INPUTS[@]}"; do [[ -e "$p" ]] && inputs+=("$p"); done
    [[ -n "$(find "${inputs[@]}" -name __pycache__ -prune -o -newer "$BUILD_STAMP" -print -quit)" ]]
}

prepare() {  # resolve interpreter and mode; needed by every command
    PY="$(pick_python)"
    detect_mode
}

do_setup() {
    ensure_deps
    enter_env
    if build_is_stale; then
        do_build
        enter_env  # pick up install/setup.bash from this build
    else
        log "build: up to date (install/)"
    fi
}

# --- commands ----------------------------------------------------------------------------------

cmd_setup() { prepare; do_setup; log "setup: ready"; }

cmd_build() {
    prepare
    ensure_deps
    enter_env
    do_build
}

cmd_run() {
    [[ "${1:-}" == -- ]] && shift
    prepare
    do_setup
    local prefix exe example
    # Exactly how `ros2 run PKG EXE` finds the executable: <package prefix>/lib/PKG/EXE.
    prefix="$(python -c "from ament_index_python.packages import get_package_prefix as g; print(g('$PKG'))")" ||
        die "the ament index does not know $PKG (is install/setup.bash sourced?)"
    for exe in run_examples reproduce; do
        [[ -x "$prefix/lib/$PKG/$exe" ]] || die "$prefix/lib/$PKG/$exe is missing or not executable"
    done
    mkdir -p "$ROOT/out"
    # The main job: both paper examples end to end over DDS (simulator, controller, reference
    # publisher, recorder as separate processes), one MCAP each, summary and figures from the MCAP.
    log "run: run_examples --out out $*"
    "$prefix/lib/$PKG/run_examples" --out out "$@" || die "run_examples failed"
    # The same examples offline (no ROS), for comparison; typical sensors into out/offline/typical/.
    for example in rov_speed ship_heading; do
        log "run: reproduce --example $example --out out/offline"
        "$prefix/lib/$PKG/reproduce" --example "$example" --out out/offline --quiet >/dev/null ||
            die "reproduce --example $example failed"
        log "run: reproduce --example $example --sensors typical --out out/offline/typical"
        "$prefix/lib/$PKG/reproduce" --example "$example" --sensors typical --out out/offline/typical --quiet \
            >/dev/null || die "reproduce --example $example --sensors typical failed"
    done
    log "run: done; ROS results in out/<example>/<sensors>/ (MCAP, summary.json, figures) and out/ros_summary.md," \
        "offline ones in out/offline/ (typical sensors: out/offline/typical/)"
}

cmd_test() {
    prepare
    do_setup
    local args=(test) a fast=0 rest=()
    for a in "$@"; do
        if [[ "$a" == --fast ]]; then fast=1; else rest+=("$a"); fi
    done
    set -- ${rest[@]+"${rest[@]}"}
    # Paths given (test/test_x.py, test/test_x.py::name): run those instead of the whole test/ folder.
    for a in "$@"; do
        [[ "$a" != -* && -e "${a%%::*}" ]] && { args=(); break; }
    done
    # CI runs on a fresh clone: no point writing .pytest_cache there.
    [[ "${CI:-}" == true ]] && args+=(-p no:cacheprovider)
    # Parallel workers (pytest-xdist); test/conftest.py groups the DDS tests onto one worker and queues
    # the longest work first. That worker mostly waits on wall-clock runs, so there is one worker per CPU
    # besides it.
    # DEV_TEST_WORKERS=1 runs serially; -n/--numprocesses, -p no:xdist or --pdb in ARGS win.
    local workers="${DEV_TEST_WORKERS:-}" parallel=1
    if [[ -z "$workers" ]]; then
        workers="$(nproc 2>/dev/null || echo 1)"
        (( workers > MAX_TEST_WORKERS )) && workers=$MAX_TEST_WORKERS
        ((fast)) || workers=$((workers + 1))   # the DDS tests' worker (none under --fast)
    fi
    [[ "$workers" =~ ^[0-9]+$ ]] || die "DEV_TEST_WORKERS=$workers is not a number"
    (( workers <= 1 )) && parallel=0
    for a in "$@"; do
        case "$a" in -n | -n* | --numprocesses* | no:xdist | -pno:xdist | --pdb | --trace) parallel=0 ;; esac
    done
    ((parallel)) && args+=(-n "$workers" --dist loadgroup --no-loadscope-reorder)
    ((fast)) && args+=(-m "$FAST_MARKERS")
    args+=("$@")
    log "test: python -m pytest ${args[*]}"
    exec python -m pytest "${args[@]}"
}

main() {
    local cmd="${1:-}"
    [[ $# -gt 0 ]] && shift
    case "$cmd" in
        setup) cmd_setup "$@" ;;
        build) cmd_build "$@" ;;
        run) cmd_run "$@" ;;
        test) cmd_test "$@" ;;
        -h | --help | help) usage ;;
        "") usage >&2; exit 2 ;;
        *) printf '[dev.sh] error: unknown command %q\n\n' "$cmd" >&2; usage >&2; exit 2 ;;
    esac
}

main "$@"
