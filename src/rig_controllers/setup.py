from setuptools import find_packages, setup

package_name = 'rig_controllers'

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
    maintainer='AOFC rig developers',
    maintainer_email='rig@example.com',
    description='The controller interface, controllers found by name, a PID, and the node that hosts any controller.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller_node = rig_controllers.controller_node:main',
        ],
        'rig.controllers': [
            'pid = rig_controllers.pid:Pid',
        ],
    },
)
