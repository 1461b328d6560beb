# shellcheck shell=bash
# The one place that sets the environment for ucika_ros: source it (bash) from the repo's
# scripts, .ci/run, benchmarks and demos:   source "$(git rev-parse --show-toplevel)/scripts/env.sh"
#
#   UCIKA_ROOT    the repository (this file's parent's parent)
#   UCIKA_VENV    the virtual environment, default $UCIKA_ROOT/.venv (override before sourcing)
#   FASTRTPS_DEFAULT_PROFILES_FILE  this repo's loopback-only Fast DDS profile (always)
#   FASTDDS_DEFAULT_PROFILES_FILE   the same (the name newer Fast DDS reads)
#   SKIP_DEFAULT_XML_FILE=1 SKIP_DEFAULT_XML=1  so a DEFAULT_FASTRTPS_PROFILES.xml in the working
#                 directory cannot override it (Fast DDS 2.14 reads SKIP_DEFAULT_XML_FILE; its
#                 documentation names SKIP_DEFAULT_XML)
#   UCIKA_DDS=loopback  the nodes apply the loopback profile (ucika_ros.bridge.dds): without it,
#                 the profile variables above would read as "the user configured DDS"
#   unset         ROS_STATIC_PEERS ROS_AUTOMATIC_DISCOVERY_RANGE ROS_LOCALHOST_ONLY
#                 ROS_DISCOVERY_SERVER FASTDDS_ENVIRONMENT_FILE (each could widen discovery)
#   ROS_DOMAIN_ID kept if set, else 42 (ucika_ros.bridge.dds.DEFAULT_DOMAIN_ID)
#   RMW_IMPLEMENTATION rmw_fastrtps_cpp (the profile is Fast DDS's)
#   AMENT_PREFIX_PATH  $UCIKA_VENV first, so ament_index_python finds the pip-installed package
#   PATH          $UCIKA_VENV/bin first
UCIKA_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
UCIKA_VENV="${UCIKA_VENV:-$UCIKA_ROOT/.venv}"
export UCIKA_ROOT UCIKA_VENV
export FASTRTPS_DEFAULT_PROFILES_FILE="$UCIKA_ROOT/config/fastdds_loopback.xml"
# Fast DDS would prefer a DEFAULT_FASTRTPS_PROFILES.xml in the working directory over the file above.
export SKIP_DEFAULT_XML_FILE=1 SKIP_DEFAULT_XML=1
export FASTDDS_DEFAULT_PROFILES_FILE="$FASTRTPS_DEFAULT_PROFILES_FILE"
export UCIKA_DDS=loopback
unset ROS_STATIC_PEERS ROS_AUTOMATIC_DISCOVERY_RANGE ROS_LOCALHOST_ONLY ROS_DISCOVERY_SERVER FASTDDS_ENVIRONMENT_FILE
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
case ":${AMENT_PREFIX_PATH:-}:" in
    *":$UCIKA_VENV:"*) ;;
    *) export AMENT_PREFIX_PATH="$UCIKA_VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
case ":$PATH:" in
    *":$UCIKA_VENV/bin:"*) ;;
    *) export PATH="$UCIKA_VENV/bin:$PATH" ;;
esac
