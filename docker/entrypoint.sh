#!/usr/bin/env bash
# Container entrypoint: source ROS 2 and the workspace, put the workspace's executables on
# PATH, then exec the command (so that the node is the direct child of the init process and
# gets its SIGINT/SIGTERM: `ros2 run` would not forward SIGTERM to the node).
#
# HSV_ROS_SETUP and HSV_WORKSPACE_SETUP override the two setup scripts; the tests use them to
# run this script outside Docker against the venv install.
set -e

ros_setup=${HSV_ROS_SETUP:-/opt/ros/jazzy/setup.bash}
workspace_setup=${HSV_WORKSPACE_SETUP:-/ws/install/setup.bash}

for setup in "$ros_setup" "$workspace_setup"; do
  if [ ! -f "$setup" ]; then
    echo "entrypoint: setup script $setup not found" >&2
    exit 1
  fi
  # shellcheck source=/dev/null
  source "$setup"
done

# colcon installs an ament_python package's console scripts in <install>/<pkg>/lib/<pkg>.
install_base=$(dirname "$workspace_setup")
for package_dir in "$install_base"/*/; do
  package_dir=${package_dir%/}
  package=${package_dir##*/}
  if [ -d "$package_dir/lib/$package" ]; then
    PATH="$package_dir/lib/$package:$PATH"
  fi
done
export PATH

exec "$@"
