#!/usr/bin/env bash
# Container entrypoint: source ROS 2 and the workspace, put the workspace's executables on
# PATH, then exec the command (so that the node is the direct child of the init process and
# gets its SIGINT/SIGTERM: `ros2 run` would not forward SIGTERM to the node).
#
# HSV_SCHEDULE (the controller service's; none if unset): a shipped schedule's NAME (no '/'
# or '.': $HSV_CONFIG_DIR/schedule_NAME.yaml) or a parameter file, loaded after the command's
# own files (--ros-args --params-file FILE appended); 'none' adds nothing.
#
# HSV_ROS_SETUP, HSV_WORKSPACE_SETUP and HSV_CONFIG_DIR (default /ws/config) override the two
# setup scripts and the parameter files' directory; the tests use them to run this script
# outside Docker against the venv install.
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

schedule=${HSV_SCHEDULE:-none}
if [ "$schedule" != none ]; then
  case $schedule in
    */* | *.*) schedule_file=$schedule ;;
    *) schedule_file=${HSV_CONFIG_DIR:-/ws/config}/schedule_$schedule.yaml ;;
  esac
  if [ ! -f "$schedule_file" ]; then
    echo "entrypoint: HSV_SCHEDULE=$schedule: no schedule file $schedule_file" >&2
    exit 2
  fi
  set -- "$@" --ros-args --params-file "$schedule_file"
fi

exec "$@"
