"""Packaging beyond pyproject.toml: the dashboard (static/) ships inside the wheel as the
data-only package ``app.static`` (found by ``app.api.main.STATIC_DIR`` in an installed copy).

static/ stays at the repository's top level (the console's page, edited on its own); the
metadata, dependencies and entry points are all in pyproject.toml.
"""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages(include=["app*", "controller*", "hardware*"]), "app.static"],
    package_dir={"app.static": "static"},
    package_data={
        "": ["*.toml", "*.json"],
        "app.static": ["*.html", "css/*", "js/*", "vendor/*/*"],
    },
)
