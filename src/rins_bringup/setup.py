from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'rins_bringup'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={PACKAGE: ['data/*.yaml', 'data/*.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/urdf', glob('urdf/*.urdf')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='rins developers',
    maintainer_email='rins@example.org',
    description=(
        'The rins command line: batch runs, analyzer, launcher, recorder, replay and'
        ' launch files.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'rins = rins_bringup.cli:main',
        ],
    },
)
