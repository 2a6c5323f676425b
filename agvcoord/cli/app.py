"""The Typer application and the one place where exceptions become messages and exit codes.

Machine-readable output goes to stdout (or ``-o``), everything for people to stderr. Exit
codes (docs/format.md): 0 success, 1 bad input or another error the tool understands, 2 usage
error (typer's own), 3 the snapshot is infeasible (the result is still written). ``stream`` reports the same
codes per line and words an internal error the same way
(:func:`agvcoord.errors.internal_error`; the codes live there too).
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import Annotated, Any, TypeVar

import typer

from agvcoord import __version__
from agvcoord.errors import (
    EXIT_ERROR,
    EXIT_INTERRUPTED,
    AgvcoordError,
    InputError,
    bounded,
    internal_error,
)

#: Settings every command group shares.
CONTEXT = {"help_option_names": ["-h", "--help"]}

app = typer.Typer(
    name="agvcoord",
    help=(
        "Coordinate AGVs on a warehouse roadmap (Digani et al., Autonomous Robots 2019).\n\n"
        "Offline, `precompute` finds which segments collide and cuts the roadmap into sectors. "
        "Online, `solve` picks one constant speed per AGV and segment for the AGVs crossing a "
        "sector, so that the sum of their crossing times is smallest and no two AGVs are ever "
        "inside mutually colliding parts of their paths at once. `verify` checks a result "
        "without trusting the solver.\n\n"
        "Exit codes: 0 ok, 1 bad input or error, 2 usage error, 3 infeasible snapshot (for "
        "simulate: the run stopped before every task was done)."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings=CONTEXT,
)


def add_group(name: str, help: str) -> typer.Typer:
    """A command group (``agvcoord NAME ...``) added to the app."""
    sub = typer.Typer(help=help, no_args_is_help=True, context_settings=CONTEXT)
    app.add_typer(sub, name=name)
    return sub


F = TypeVar("F", bound=Callable[..., Any])


def err_console() -> Any:
    """The rich console on stderr (imported on first use: ``--help`` does without rich)."""
    from agvcoord.cli.render import stderr_console

    return stderr_console()


def say(message: str) -> None:
    """One line for people, on stderr."""
    print(message, file=sys.stderr)


def handle_errors(func: F) -> F:
    """Turn agvcoord's exceptions into one line per problem and an exit code; the only place."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except (typer.Exit, typer.Abort, typer.BadParameter):
            # A usage error found inside a command is the framework's to print, with the
            # usage line and exit code 2; it is not an internal error.
            raise
        except InputError as exc:
            for problem in bounded(exc.problems):  # the first 20 and a count of the rest
                say(f"error: {problem}")
            raise typer.Exit(EXIT_ERROR) from None
        except AgvcoordError as exc:
            say(f"error: {exc}")
            raise typer.Exit(EXIT_ERROR) from None
        except KeyboardInterrupt:
            say("interrupted")
            raise typer.Exit(EXIT_INTERRUPTED) from None
        except BrokenPipeError:
            raise typer.Exit(EXIT_ERROR) from None
        except Exception as exc:
            say(f"error: {internal_error(exc, 'the input files')}")
            raise typer.Exit(EXIT_ERROR) from None

    return wrapper  # type: ignore[return-value]


def _version(value: bool) -> None:
    if value:
        print(f"agvcoord {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """Root options."""
