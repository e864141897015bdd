"""Installs locogen: the locogen_suite dm_control domains, their models and the agents package."""

import setuptools

setuptools.setup(
    name='locogen',
    version='0.1.0',
    description='Generalizing locomotion controllers on dm_control: an Ant domain and agents.',
    long_description=open('README.md', encoding='utf-8').read(),
    long_description_content_type='text/markdown',
    license='Apache-2.0',
    license_files=['LICENSE'],
    # No project_urls: the project has no public home to point at yet.
    classifiers=[
        'Development Status :: 3 - Alpha',
        'Intended Audience :: Science/Research',
        'License :: OSI Approved :: Apache Software License',
        'Programming Language :: Python :: 3',
        'Programming Language :: Python :: 3 :: Only',
        'Topic :: Scientific/Engineering :: Artificial Intelligence',
    ],
    python_requires='>=3.9',
    # The MJCF models live in the top-level xml/ folder (data only, no __init__.py: a package
    # named `xml` would shadow the standard library). locogen_suite/models is a symlink to it, so
    # both editable and regular installs reach them as the resource package locogen_suite.models.
    # (A package_dir mapping alone is not seen by setuptools' editable finder for a subpackage.)
    # The assets the models include, common/*.xml, go with them, so that they load by path.
    packages=['locogen_suite', 'locogen_suite.models', 'agents', 'agents.adders',
              'agents.learners', 'agents.methods', 'agents.comparison'],
    package_data={'locogen_suite.models': ['*.xml', 'common/*.xml'],
                  'agents': ['pretrained/*.pt', 'pretrained/*.json', 'pretrained/*.md']},
    install_requires=[
        'dm-control>=1.0.14',
        'mujoco>=3.0',
        'numpy>=1.23',
        'absl-py>=1.0',
        'lxml',
    ],
    extras_require={
        # torch is the agents' dependency only; ask for a range so an installed CPU wheel is used.
        'agents': ['torch>=2.1'],
        'gym': ['gymnasium>=1.0', 'shimmy[dm-control]>=1.3'],
        'video': ['imageio>=2.20', 'imageio-ffmpeg'],
        'plots': ['matplotlib>=3.5'],
        'sb3': ['stable-baselines3>=2.3'],
        'test': ['pytest>=7'],
        # Ray core only, for --actors=ray (agents/ray_env.py); 'ray[default]' adds the dashboard.
        'distributed': ['ray>=2.40,<3'],
        'all': ['torch>=2.1', 'gymnasium>=1.0', 'shimmy[dm-control]>=1.3', 'imageio>=2.20',
                'imageio-ffmpeg', 'matplotlib>=3.5', 'stable-baselines3>=2.3', 'pytest>=7',
                'ray>=2.40,<3'],
    },
    # No gymnasium.envs entry point: Gymnasium 1.0 dropped plugin loading. `import locogen_suite`
    # registers the ids (locogen_suite/gym_envs.py), and so does naming the module in the id,
    # gym.make('locogen_suite.gym_envs:locogen/AntGoto-v0').
)
