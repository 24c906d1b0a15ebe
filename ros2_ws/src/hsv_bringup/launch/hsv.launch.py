"""Launch the HSV simulator with a full ROS 2 install: plant, controller, tuner, recorder.

    ros2 launch hsv_bringup hsv.launch.py [time_mode:=realtime] [real_time_factor:=2.0]
        [gains:=/path/to/gains.yaml] [schedule:=default] [record:=true] [foxglove:=true]
        [plant_params:=...] ...

Every node loads its parameter file from share/hsv_bringup/config, the same files that
docker/compose.yaml and `hsv up` use (hsv_bringup.ros.config_files); an argument replaces a file.
The controller loads controller.yaml, then the gains preset, then the gain schedule of
schedule:= (none by default: the paper's fixed gains). Nodes other than the plant run
on simulation time (use_sim_time in their files). Without ROS 2 (the venv), use `hsv up`.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def config(name):
    """share/hsv_bringup/config/<name>."""
    return PathJoinSubstitution([FindPackageShare('hsv_bringup'), 'config', name])


# (name, default, description) of each launch argument.
ARGUMENTS = (
    ('time_mode', 'lockstep', "'lockstep' (reproducible, as fast as possible) or 'realtime'"),
    ('real_time_factor', '1.0', 'simulation seconds per wall second in realtime mode'),
    ('record', 'false', 'also start hsv_recorder (bag in bags/ under the working directory)'),
    ('plant_params', config('plant.yaml'), 'hsv_plant parameter file'),
    ('controller_params', config('controller.yaml'), 'hsv_controller parameter file'),
    ('gains', config('gains_paper.yaml'), 'controller gains preset file'),
    (
        'schedule',
        'none',
        "controller gain schedule: 'none' (fixed gains), a shipped schedule's name ('default': "
        'config/schedule_default.yaml) or a parameter file of hsv schedule',
    ),
    ('tuner_params', config('tuner.yaml'), 'gm_tuner parameter file'),
    ('recorder_params', config('recorder.yaml'), 'hsv_recorder parameter file'),
    ('foxglove', 'false', 'also start hsv_foxglove: the run live in Foxglove, ws://localhost:8765'),
    ('foxglove_params', config('foxglove.yaml'), 'hsv_foxglove parameter file'),
)


def node(package, executable, parameters, **options):
    """The node of ``executable``, named like it, its output on the console."""
    return Node(
        package=package,
        executable=executable,
        name=executable,
        output='screen',
        parameters=parameters,
        **options,
    )


def schedule_files(value):
    """The controller's parameter files of ``schedule:=value``: none for 'none', a NAME (no '/'
    or '.') is the shipped config/schedule_NAME.yaml, anything else a file."""
    if value in ('', 'none'):
        return []
    if '/' not in value and '.' not in value:
        return [config(f'schedule_{value}.yaml')]
    return [value]


def controller(context):
    """The controller node, with the schedule's file (resolved at launch) after its gains."""
    schedule = schedule_files(context.launch_configurations['schedule'])
    arg = LaunchConfiguration
    return [
        node(
            'hsv_controller', 'hsv_controller', [arg('controller_params'), arg('gains'), *schedule]
        )
    ]


def generate_launch_description():
    arg = LaunchConfiguration
    plant_time = {
        'time_mode': arg('time_mode'),
        'real_time_factor': ParameterValue(arg('real_time_factor'), value_type=float),
    }
    return LaunchDescription(
        [
            *(
                DeclareLaunchArgument(name, default_value=default, description=description)
                for name, default, description in ARGUMENTS
            ),
            node('hsv_sim', 'hsv_plant', [arg('plant_params'), plant_time]),
            OpaqueFunction(function=controller),
            node('gm_tuner', 'gm_tuner', [arg('tuner_params')]),
            node(
                'hsv_sim',
                'hsv_recorder',
                [arg('recorder_params')],
                condition=IfCondition(arg('record')),
            ),
            node(
                'hsv_bringup',
                'hsv_foxglove',
                [arg('foxglove_params')],
                condition=IfCondition(arg('foxglove')),
            ),
        ]
    )
