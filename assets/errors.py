"""Exceptions raised by the asset pipeline. All are ValueError / FileNotFoundError subclasses, so the
CLI prints them as one line."""

from __future__ import annotations


class AssetError(ValueError):
    """Base class of asset errors caused by user input."""


class AssetParameterError(AssetError):
    """A parameter spec is invalid; the message names the parameter, its value and the rule."""


class UnknownAssetError(AssetError):
    """No generator or user asset is registered under the requested name."""


class MeshCheckError(AssetError):
    """A mesh failed a check (watertight, positive volume, consistent winding, plausible size)."""


class AssetFileNotFoundError(FileNotFoundError):
    """A user mesh file (``tacsim assets add PATH``) does not exist."""
