from glob import glob

from setuptools import find_packages, setup

package_name = 'rig_foxglove'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/layouts', glob('layouts/*.json')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='AOFC rig developers',
    maintainer_email='rig@example.com',
    description='A Foxglove WebSocket bridge of the rig graph: topics as CDR with ros2msg schemas, and parameters.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'foxglove_node = rig_foxglove.foxglove_node:main',
        ],
    },
)
