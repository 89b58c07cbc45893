from setuptools import find_packages, setup

PACKAGE = 'rins_nav'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={PACKAGE: ['data/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='rins developers',
    maintainer_email='rins@example.org',
    description=(
        'Strapdown navigation node with turntable rotation'
        ' compensation.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'nav_node = rins_nav.nav_node:main',
        ],
    },
)
