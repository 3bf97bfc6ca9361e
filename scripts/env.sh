# Source this file (bash) to get a shell with the built workspace: `. scripts/env.sh`
# Run scripts/bootstrap.sh first. Works from any directory.
#  - venv mode (default): activates .venv (ROS 2 Jazzy from PyPI wheels) and points
#    AMENT_PREFIX_PATH / CMAKE_PREFIX_PATH at it before sourcing install/setup.bash;
#  - stock mode (bootstrap --stock): expects /opt/ros/jazzy to be sourced already.
# Either way src/swarm_core is put first on PYTHONPATH so the ROS-free core runs from source.

# colcon's and venv's setup scripts are not written for `set -u`: relax it while sourcing them.
case $- in *u*) _swarm_nounset=1; set +u ;; *) _swarm_nounset=0 ;; esac

_swarm_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/.." && pwd)"
_swarm_mode="venv"
if [ -f "$_swarm_root/install/.swarm_mode" ]; then
  _swarm_mode="$(cat "$_swarm_root/install/.swarm_mode")"
fi

if [ "$_swarm_mode" = "venv" ]; then
  if [ ! -f "$_swarm_root/.venv/bin/activate" ]; then
    echo "env.sh: $_swarm_root/.venv is missing. Fix: run $_swarm_root/scripts/bootstrap.sh" >&2
    [ "$_swarm_nounset" = 1 ] && set -u
    return 1 2>/dev/null || exit 1
  fi
  # shellcheck disable=SC1091
  . "$_swarm_root/.venv/bin/activate"
  export AMENT_PREFIX_PATH="$VIRTUAL_ENV"
  export CMAKE_PREFIX_PATH="$VIRTUAL_ENV"
fi

if [ -f "$_swarm_root/install/setup.bash" ]; then
  # shellcheck disable=SC1091
  . "$_swarm_root/install/setup.bash"
else
  echo "env.sh: $_swarm_root/install/setup.bash is missing. Fix: run $_swarm_root/scripts/bootstrap.sh" >&2
  [ "$_swarm_nounset" = 1 ] && set -u
  return 1 2>/dev/null || exit 1
fi

export PYTHONPATH="$_swarm_root/src/swarm_core${PYTHONPATH:+:$PYTHONPATH}"
export SWARM_ROOT="$_swarm_root"
if [ "$_swarm_nounset" = 1 ]; then set -u; fi
unset _swarm_root _swarm_mode _swarm_nounset
