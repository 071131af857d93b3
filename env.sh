# shellcheck shell=bash
# Source this file to use the sea_vsic workspace:   source env.sh
#
# Puts the virtual environment (ROS 2 Jazzy wheels, numpy, scipy, rosbags, colcon)
# and the colcon install space on the path, and keeps DDS on this machine.
# Safe to source more than once; safe to source before the workspace is built.

SEA_VSIC_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
export SEA_VSIC_ROOT
export SEA_VSIC_VENV="${SEA_VSIC_VENV:-$SEA_VSIC_ROOT/.venv}"

# DDS discovery must never leave the machine. Not overridable on purpose.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# Tests and scripts pick their own domain; this is the interactive default.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
export ROS_HOME="$SEA_VSIC_ROOT/.ros"
export ROS_LOG_DIR="$SEA_VSIC_ROOT/.ros/log"
export PYTHONDONTWRITEBYTECODE=1

if [ -d "$SEA_VSIC_VENV" ]; then
  export VIRTUAL_ENV="$SEA_VSIC_VENV"
  case ":$PATH:" in *":$SEA_VSIC_VENV/bin:"*) ;; *) export PATH="$SEA_VSIC_VENV/bin:$PATH" ;; esac
  # ament_index lookups (message packages, rmw) need the venv prefix itself.
  case ":${AMENT_PREFIX_PATH:-}:" in
    *":$SEA_VSIC_VENV:"*) ;;
    *) export AMENT_PREFIX_PATH="$SEA_VSIC_VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
  esac
fi

# The colcon install space, through colcon's own generated script (it knows the
# --symlink-install develop paths). Sourced with nounset off: colcon's scripts
# read unset variables.
if [ -f "$SEA_VSIC_ROOT/install/local_setup.bash" ]; then
  _sea_vsic_u=$(set +o | grep nounset); set +u
  # shellcheck disable=SC1091
  COLCON_TRACE='' source "$SEA_VSIC_ROOT/install/local_setup.bash"
  eval "$_sea_vsic_u"; unset _sea_vsic_u
fi
