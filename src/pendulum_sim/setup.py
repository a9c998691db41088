from glob import glob

from setuptools import find_packages, setup

package_name = 'pendulum_sim'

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
    description=('Emulated ECP Model 205 three-disk torsional pendulum (eq. 33-34) and its'
                 ' amplifier nonlinearities (Fig. 8).'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'pendulum_node = pendulum_sim.pendulum_node:main',
            'actuator_node = pendulum_sim.actuator_node:main',
            'fault_node = pendulum_sim.fault_node:main',
        ],
    },
)
