# HSV simulator on the official ROS 2 Jazzy image (Ubuntu 24.04, Python 3.12).
# Build context: the repository root. docker/compose.yaml builds it as hsv-sim:jazzy; by hand:
#   docker build -f docker/Dockerfile -t hsv-sim:jazzy .
FROM ros:jazzy-ros-base

# The user that runs the nodes. Match your own ids so that bags written to the mounted
# bags/ directory belong to you: HSV_UID=$(id -u) HSV_GID=$(id -g) docker compose build.
ARG HSV_UID=1000
ARG HSV_GID=1000

SHELL ["/bin/bash", "-o", "pipefail", "-c"]

# ROS 2 and colcon come from the image. colcon and the MCAP storage plugin of rosbag2
# (`ros2 bag record -s mcap`, `ros2 bag play` of the project's bags) are normally part of
# ros-base already; they are named so that the image does not depend on it.
# python3-venv: the venv below.
RUN apt-get update \
    && apt-get install -y --no-install-recommends \
        python3-venv \
        python3-colcon-common-extensions \
        ros-jazzy-rosbag2-storage-mcap \
    && rm -rf /var/lib/apt/lists/*

# The run-time Python libraries at the pins of requirements.txt (docker/pins.py selects
# them). Ubuntu 24.04 marks its Python as externally managed (PEP 668), so pip goes into a
# venv rather than over apt's packages with --break-system-packages: the venv's
# --system-site-packages keeps ROS 2 and colcon importable, its pinned numpy, scipy, ...
# shadow Ubuntu's older copies only for the project's processes, and apt's own Python
# programs (the ros2 command line) keep the versions they were built with.
ENV VIRTUAL_ENV=/opt/hsv/venv
ENV PATH=${VIRTUAL_ENV}/bin:${PATH}
COPY requirements.txt docker/pins.py /tmp/hsv/
RUN python3 -m venv --system-site-packages "${VIRTUAL_ENV}" \
    && python3 /tmp/hsv/pins.py /tmp/hsv/requirements.txt > /tmp/hsv/pins.txt \
    && pip install --no-cache-dir --disable-pip-version-check -r /tmp/hsv/pins.txt \
    && rm -rf /tmp/hsv

# The workspace, laid out as in the repository: ros2_ws/src links to the top-level packages.
# colcon runs under the venv's interpreter, so the installed executables start with it.
WORKDIR /ws
COPY hsv_sim hsv_sim
COPY hsv_controller hsv_controller
COPY gm_tuner gm_tuner
COPY ros2_ws/src ros2_ws/src
RUN source /opt/ros/jazzy/setup.bash \
    && python -m colcon --log-base /tmp/colcon-log build \
        --base-paths ros2_ws/src --build-base /tmp/colcon-build --install-base /ws/install \
    && rm -rf /tmp/colcon-log /tmp/colcon-build

# /ws/config: short name of the installed parameter files, for compose.yaml's commands.
RUN ln -s /ws/install/hsv_bringup/share/hsv_bringup/config /ws/config
COPY docker/fastdds_udp.xml /ws/fastdds_udp.xml
COPY docker/entrypoint.sh /usr/local/bin/hsv-entrypoint

# Ubuntu 24.04 images come with a user and group "ubuntu" holding id 1000: make room.
# --non-unique: a host id may belong to another account of the image.
RUN if id -u ubuntu > /dev/null 2>&1; then userdel --remove ubuntu 2> /dev/null; fi \
    && if getent group ubuntu > /dev/null; then groupdel ubuntu; fi \
    && groupadd --non-unique --gid "${HSV_GID}" hsv \
    && useradd --non-unique --uid "${HSV_UID}" --gid "${HSV_GID}" --create-home \
        --shell /bin/bash hsv \
    && install -d -o hsv -g hsv /home/hsv/bags

# DDS between containers over UDP only (see fastdds_udp.xml); compose may override these.
ENV FASTRTPS_DEFAULT_PROFILES_FILE=/ws/fastdds_udp.xml \
    RMW_IMPLEMENTATION=rmw_fastrtps_cpp \
    PYTHONUNBUFFERED=1

USER hsv
WORKDIR /home/hsv
ENTRYPOINT ["/usr/local/bin/hsv-entrypoint"]
CMD ["bash"]
