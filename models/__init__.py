"""fmu-drill's model data (package data, read through importlib.resources): the parameter
presets (``presets/*.toml``, ``presets/strings/*.toml``) and the FMU definitions.

No code runs here; the import name ``fmu_drill_models`` is the installed name of the
repository's ``models/`` folder (pyproject.toml ``[tool.setuptools.package-dir]``).
"""
