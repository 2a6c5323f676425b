"""The ``agvcoord`` command line: each command parses, calls one library function, prints.

:mod:`~agvcoord.cli.app` holds the Typer application and the one place where exceptions
become messages and exit codes; :mod:`~agvcoord.cli.options` the choices and options commands
share; one module per command group registers its commands on import, in the order of
``agvcoord --help``. Nothing here imports numpy, scipy, pydantic or matplotlib: commands
import the library when they run.
"""

# Importing a command module registers its commands: in this order, that of --help.
# isort: off
from agvcoord.cli import precompute, snapshot, solve, catalog, exchange, plot, simulate, bench  # noqa: F401
from agvcoord.cli.app import app

# isort: on

__all__ = ["app", "main"]


def main() -> None:
    """Entry point of the ``agvcoord`` script."""
    app()
