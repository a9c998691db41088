from glob import glob

from setuptools import find_packages, setup

package_name = 'rig_bag'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='AOFC rig developers',
    maintainer_email='rig@example.com',
    description='Recording the rig to rosbag2-compatible MCAP bags (ros2 profile, metadata.yaml version 9).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'recorder_node = rig_bag.recorder_node:main',
        ],
    },
)
