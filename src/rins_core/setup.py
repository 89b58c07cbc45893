from setuptools import find_packages, setup

PACKAGE = 'rins_core'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={PACKAGE: ['data/*.yaml', 'py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='rins developers',
    maintainer_email='rins@example.org',
    description=(
        'Pure math library of rins: rotations, WGS-84 Earth, turntable kinematics, IMU'
        ' truth and error model, strapdown navigation, error analysis. No ROS imports.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
