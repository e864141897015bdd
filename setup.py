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
    # Each lower end below is a version the tests were run on, and BUILD_NOTES.md ("Tested
    # versions") says which tests; the upper ends are open, and CI tests what pip resolves at every
    # submission. Python 3.11 is the only one tested: older ones may work, unchecked.
    python_requires='>=3.11',
    # The MJCF models live in the top-level xml/ folder (data only, no __init__.py: a package
    # named `xml` would shadow the standard library). locogen_suite/models is a symlink to it, so
    # both editable and regular installs reach them as the resource package locogen_suite.models.
    # (A package_dir mapping alone is not seen by setuptools' editable finder for a subpackage.)
    # The assets the models include, common/*.xml, go with them, so that they load by path.
    packages=['locogen_suite', 'locogen_suite.models', 'agents', 'agents.adders',
              'agents.comparison', 'agents.envs', 'agents.experiments', 'agents.learners',
              'agents.methods', 'agents.planning', 'agents.policies', 'agents.utils'],
    package_data={'locogen_suite.models': ['*.xml', 'common/*.xml'],
                  'agents': ['pretrained/*.pt', 'pretrained/*.json', 'pretrained/*.md',
                             'pretrained/before_takeover/*.pt',
                             'pretrained/before_takeover/*.json']},
    install_requires=[
        'dm-control>=1.0.37',  # The release that follows MuJoCo 3.5.0 (each follows one).
        'mujoco>=3.5.0',  # The first whose Python bindings have mj_copyData (the planner's).
        'numpy>=1.26.4',
        'absl-py>=1.4.0',
        'lxml>=4.9.4',
    ],
    extras_require={
        # torch is the agents' dependency only; ask for a range so an installed CPU wheel is used.
        'agents': ['torch>=2.13.0'],
        'gym': ['gymnasium>=1.0.0', 'shimmy[dm-control]>=2.0.0'],
        'video': ['imageio>=2.31.0', 'imageio-ffmpeg>=0.5.1'],
        'plots': ['matplotlib>=3.7.5'],
        'sb3': ['stable-baselines3>=2.4.0'],
        'test': ['pytest>=7.4.4'],
        # Ray core only, for --actors=ray (agents/envs/ray_env.py); 'ray[default]' adds the
        # dashboard.
        'distributed': ['ray>=2.40.0,<3'],
        # A run writes TensorBoard logs (RUN/tb/) where tensorboard is installed, CSV always.
        'tensorboard': ['tensorboard>=2.22.0'],
        # benchmarks/mutation_score.py only: it reads mutmut 3's mutant names and .meta files.
        'mutation': ['mutmut>=3.10,<4'],
        'all': ['torch>=2.13.0', 'gymnasium>=1.0.0', 'shimmy[dm-control]>=2.0.0',
                'imageio>=2.31.0', 'imageio-ffmpeg>=0.5.1', 'matplotlib>=3.7.5',
                'stable-baselines3>=2.4.0', 'pytest>=7.4.4', 'ray>=2.40.0,<3',
                'tensorboard>=2.22.0'],
    },
    # No gymnasium.envs entry point: Gymnasium 1.0 dropped plugin loading. `import locogen_suite`
    # registers the ids (locogen_suite/gym_envs.py), and so does naming the module in the id,
    # gym.make('locogen_suite.gym_envs:locogen/AntGoto-v0').
)
