from setuptools import find_packages, setup

package_name = 'hsv_controller'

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
    description='Cascaded HSV control law and the controller node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'hsv_controller = hsv_controller.ros.controller_node:main',
        ],
    },
)
