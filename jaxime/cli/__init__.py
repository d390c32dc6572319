"""The ``jaxime`` command line: ``jaxime COMMAND --help`` for each command."""

from ._main import main as main

__all__ = ["main"]
