"""Package discovery for setuptools (everything else is in pyproject.toml).

Three folders of the repository are installed under the one import name
``prr_dyn``: ``prr_dyn/`` itself, ``control/`` as ``prr_dyn.control`` and
``urdf/`` as ``prr_dyn.urdf`` (docs/architecture.md says why). Every
sub-package below them is found by :func:`setuptools.find_packages`, so a new
sub-package ships in a wheel without editing a list.
"""
from setuptools import find_packages, setup

#: Import name → folder of the repository.
ROOTS = {"prr_dyn": "prr_dyn", "prr_dyn.control": "control", "prr_dyn.urdf": "urdf"}

packages = [f"{name}.{sub}" if sub else name
            for name, folder in ROOTS.items() for sub in ["", *find_packages(folder)]]

setup(
    package_dir=ROOTS,
    packages=packages,
    # Data by kind, in every package: mechanism descriptions, side files,
    # experiment files, stored results, and the formats' README.
    package_data={"": ["*.urdf", "*.yaml", "*.json", "*.md"], "prr_dyn": ["experiment_files/*.yaml"]},
)
