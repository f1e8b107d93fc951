"""Data package: vehicle, gain and trajectory files shipped with the companion.

Installed as ``companion.configs`` (see pyproject.toml); holds no code.
"""
