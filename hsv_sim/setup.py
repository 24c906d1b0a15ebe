from setuptools import find_packages, setup

package_name = 'hsv_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='HSV simulator maintainers',
    maintainer_email='hsv-sim@users.noreply.github.com',
    description='HSV longitudinal model, plant node, MCAP bag recorder and replayer.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'hsv_plant = hsv_sim.ros.plant_node:main',
            'hsv_recorder = hsv_sim.ros.recorder_node:main',
            'hsv_recording_plant = hsv_sim.ros.recording_plant:main',
            'hsv_replay = hsv_sim.ros.replay_node:main',
        ],
    },
)
