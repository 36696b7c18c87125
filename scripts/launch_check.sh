#!/usr/bin/env bash
# Check the launch files against ROS 2 Jazzy's own `launch` / `launch_ros` libraries without a ROS 2 install:
# fetch the pinned Jazzy commits of ros2/launch and ros2/launch_ros, install their two PyPI dependencies
# into a scratch folder (never into .venv), and run test/test_launch.py through scripts/dev.sh with
# those on PYTHONPATH. Run `bash scripts/launch_check.sh --help` for the options.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

# The commits the launch files were checked against (the Jazzy releases launch 3.4.3, launch_ros 0.26.6).
LAUNCH_COMMIT=09403fcebedb68dd259e9ab6b35bd8712b6596ec
LAUNCH_ROS_COMMIT=62c56e53e86812023697fe330c83d327f54e7b18
# launch's and launch_ros's own Python dependencies that are on PyPI (the versions Jazzy ships).
PYPI_DEPS=(osrf_pycommon==2.0.2 lark==1.1.9)

usage() {
    cat <<EOF
usage: bash scripts/launch_check.sh [PYTEST_ARGS...]

Runs 'bash scripts/dev.sh test test/test_launch.py PYTEST_ARGS' with the Jazzy 'launch', 'launch_ros'
and 'ros2launch' Python packages (ros2/launch $LAUNCH_COMMIT, release 3.4.3;
ros2/launch_ros $LAUNCH_ROS_COMMIT, release 0.26.6) and ${PYPI_DEPS[*]} on PYTHONPATH,
plus a stand-in 'composition_interfaces' (not on PyPI; launch_ros imports it for composable nodes
only, which no launch file here uses). Fails, instead of letting the test skip, if 'launch' does
not import from there. Example: bash scripts/launch_check.sh -q -s -p no:xdist

environment:
  LAUNCH_CHECK_DIR  scratch folder for the sources and packages (default: \$XDG_CACHE_HOME or ~/.cache,
                    then marine_adaptive_control/launch_check); reused when already set up
  LAUNCH_SRC        git repository of ros2/launch (URL or path; default https://github.com/ros2/launch.git)
  LAUNCH_ROS_SRC    git repository of ros2/launch_ros (default https://github.com/ros2/launch_ros.git)
EOF
}

log() { printf '[launch_check] %s\n' "$*" >&2; }
die() { printf '[launch_check] error: %s\n' "$*" >&2; exit 1; }

case "${1:-}" in -h | --help) usage; exit 0 ;; esac

DIR="${LAUNCH_CHECK_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/marine_adaptive_control/launch_check}"
mkdir -p "$DIR"
DIR="$(cd "$DIR" && pwd)"

# Extract repository $1 at commit $2 into $DIR/$3 (once: a stamp file names the commit).
checkout() {
    local src=$1 commit=$2 name=$3 git_dir="$DIR/$3.git"
    if [[ -f "$DIR/$name/.commit" && "$(cat "$DIR/$name/.commit")" == "$commit" ]]; then
        return
    fi
    log "fetching $name $commit from $src"
    rm -rf "$git_dir" "$DIR/$name"
    git init -q --bare "$git_dir"
    git --git-dir="$git_dir" fetch -q --depth 1 "$src" "$commit" ||
        die "could not fetch $commit from $src (set ${name^^}_SRC to a clone of ros2/$name)"
    mkdir -p "$DIR/$name"
    git --git-dir="$git_dir" archive "$commit" | tar -x -C "$DIR/$name"
    rm -rf "$git_dir"
    printf '%s\n' "$commit" >"$DIR/$name/.commit"
}

checkout "${LAUNCH_SRC:-https://github.com/ros2/launch.git}" "$LAUNCH_COMMIT" launch
checkout "${LAUNCH_ROS_SRC:-https://github.com/ros2/launch_ros.git}" "$LAUNCH_ROS_COMMIT" launch_ros

# .venv (dev.sh setup) provides the interpreter and rclpy; the PyPI packages go to $DIR/pylib only.
bash "$ROOT/scripts/dev.sh" setup
PY="$ROOT/.venv/bin/python"
if [[ ! -f "$DIR/pylib/.deps" || "$(cat "$DIR/pylib/.deps")" != "${PYPI_DEPS[*]}" ]]; then
    log "installing ${PYPI_DEPS[*]} into $DIR/pylib"
    rm -rf "$DIR/pylib"
    PIP_DISABLE_PIP_VERSION_CHECK=1 "$PY" -m pip install -q --target "$DIR/pylib" "${PYPI_DEPS[@]}" ||
        die "pip install --target $DIR/pylib ${PYPI_DEPS[*]} failed"
    printf '%s\n' "${PYPI_DEPS[*]}" >"$DIR/pylib/.deps"
fi

# composition_interfaces: the names launch_ros imports at module level (LoadComposableNodes only).
mkdir -p "$DIR/shim/composition_interfaces"
printf '%s\n' '"""Stand-in: not on PyPI; launch_ros imports it only for LoadComposableNodes."""' \
    >"$DIR/shim/composition_interfaces/__init__.py"
cat >"$DIR/shim/composition_interfaces/srv.py" <<'EOF'
"""Names only: launch_ros uses these in type annotations at import time; making a request fails loudly."""


class _Unavailable:
    def __init__(self, *args, **kwargs):
        raise RuntimeError("composition_interfaces is a stand-in here (not on PyPI): no composable nodes")


class LoadNode:
    Request = _Unavailable
    Response = _Unavailable


class UnloadNode(LoadNode):
    pass


class ListNodes(LoadNode):
    pass
EOF

export PYTHONPATH="$DIR/launch/launch:$DIR/launch_ros/launch_ros:$DIR/launch_ros/ros2launch:$DIR/pylib:$DIR/shim${PYTHONPATH:+:$PYTHONPATH}"
# The test module skips when `launch` does not import; here that is an error.
(cd "$DIR" && "$PY" -c '
import sys
import launch, launch_ros, ros2launch.api
ok = hasattr(launch, "LaunchService") and launch.__file__.startswith(sys.argv[1])
sys.exit(0 if ok else f"launch resolves to {launch.__file__}, not {sys.argv[1]}")
' "$DIR/launch/") || die "the Jazzy launch libraries do not import from $DIR (see above)"
log "launch $LAUNCH_COMMIT, launch_ros $LAUNCH_ROS_COMMIT from $DIR"
exec bash "$ROOT/scripts/dev.sh" test "$ROOT/test/test_launch.py" "$@"
