"""The package layout, which setup.cfg cannot express: `assets/` ships inside the wheel.

The repository keeps `assets/` at its top level; the wheel carries it as the package-data folder
`pallet_suite/assets` (found at run time by `pallet_suite.resources`). A mapped folder cannot be
combined with `packages = find:` in setup.cfg, so the package list is built here. Everything else
(metadata, requirements, extras, entry points) lives in setup.cfg.
"""
from setuptools import find_packages, setup

setup(
    packages=find_packages(include=["pallet_suite", "pallet_suite.*", "train", "train.*",
                                    "hardware", "hardware.*"]) + ["pallet_suite.assets"],
    package_dir={"pallet_suite.assets": "assets"},
    package_data={"pallet_suite.assets": ["**/*"], "pallet_suite.arm.models": ["assets/*.xml"]},
)
