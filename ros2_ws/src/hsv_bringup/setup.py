from glob import glob

from setuptools import find_packages, setup

package_name = 'hsv_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
        (
            'share/' + package_name + '/config',
            glob('config/*.yaml') + glob('config/*.xml') + glob('config/*.json'),
        ),
        ('share/' + package_name + '/layouts', glob('layouts/*.json')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='HSV simulator maintainers',
    maintainer_email='hsv-sim@users.noreply.github.com',
    description='HSV bringup: launch file, parameter files, the hsv command line.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'hsv = hsv_bringup.cli:main',
            'hsv_foxglove = hsv_bringup.ros.foxglove_bridge:main',
        ],
    },
)
