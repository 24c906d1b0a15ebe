from setuptools import find_packages, setup

package_name = 'gm_tuner'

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
    description='Guardian-map gain tuning and the tuning service node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'gm_tuner = gm_tuner.ros.tuner_node:main',
        ],
    },
)
