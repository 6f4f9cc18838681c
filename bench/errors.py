"""The exit contract of the bench's commands: what counts as bad input, what as a failed run.

Every command (``bench ...`` and the node processes ``python -m bench.nodes ...``) ends a failure with
one line ``bench: error: ...`` on stderr, never a traceback, and a status that says whose fault it was::

    status  meaning                                   raised as
    0       done
    1       a run that failed: a node died, a run     RunFailed (RunIncomplete), LaunchError,
            was aborted or incomplete, a numerical    CommandError, and any other exception
            failure, any unexpected error             (the line names its type)
    2       bad arguments, config or input files,     BadInput (ConfigError, PsdFileError),
            a missing optional dependency             MissingDependency, click usage errors
    130     interrupted (Ctrl-C)                      KeyboardInterrupt, click.Abort

:func:`failure` is the one place that turns an exception into that line and status;
:class:`ContractGroup` applies it to a click command tree. ``BENCH_TRACEBACK=1`` in the environment
also prints the traceback of a failed run (status 1), for debugging.
"""

from __future__ import annotations

import functools
import importlib
import os
import sys
import traceback
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import click

F = typing.TypeVar("F", bound=Callable[..., Any])

EXIT_OK = 0
EXIT_RUN_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130

PREFIX = "bench: error: "
TRACEBACK_ENV = "BENCH_TRACEBACK"

OPTIONAL_DEPENDENCIES: dict[str, str] = {"zenoh": "eclipse-zenoh", "rerun": "rerun-sdk"}
"""Importable module -> the distribution to install for it (``pip install ...``)."""

# Run failures of lower layers that are not BenchErrors (they predate this module): checked through
# sys.modules so that mapping them never imports zenoh; a module not yet imported raised nothing.
_RUN_FAILURES: tuple[tuple[str, str], ...] = (
    ("bench.transport.launcher", "LaunchError"),
    ("bench.transport.node", "CommandError"),
)


class BenchError(Exception):
    """A failure the bench anticipates; :attr:`exit_status` says whose fault it is."""

    exit_status = EXIT_RUN_FAILED


class BadInput(BenchError):
    """Bad arguments, config or input file: the message names the bad value (exit status 2)."""

    exit_status = EXIT_BAD_INPUT


class RunFailed(BenchError):
    """A run that did not complete: a node died, a run was aborted or incomplete (exit status 1)."""

    exit_status = EXIT_RUN_FAILED


class MissingDependency(BadInput):
    """An optional dependency that is not importable; the message says what to install."""

    def __init__(self, module: str, who: str) -> None:
        dist = OPTIONAL_DEPENDENCIES.get(module, module)
        super().__init__(f"{who} needs {dist}: pip install {dist}")
        self.module = module


def require(module: str, who: str) -> None:
    """Import ``module`` or raise :class:`MissingDependency`.

    Parameters
    ----------
    module : str
        Module name, e.g. ``"zenoh"`` (:data:`OPTIONAL_DEPENDENCIES` maps it to what to install).
    who : str
        What needs it, for the message, e.g. ``"bench up"``.
    """
    try:
        importlib.import_module(module)
    except ImportError as exc:
        raise MissingDependency(module, who) from exc


def needs(*modules: str) -> Callable[[F], F]:
    """Decorator: the click command checks ``modules`` are importable before it runs (:func:`require`).

    Put it below ``@click.command`` and the options, so the check runs after the arguments are parsed:
    bad arguments are reported first, and ``bench --help`` never imports ``modules``.
    """
    def decorate(fn: F) -> F:
        @functools.wraps(fn)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            ctx = click.get_current_context(silent=True)
            who = ctx.command_path if ctx is not None else fn.__name__
            for module in modules:
                require(module, who)
            return fn(*args, **kwargs)
        return typing.cast(F, wrapper)
    return decorate


@dataclass(frozen=True)
class Failure:
    """How one exception ends a command: exit status and the error line (None: print nothing)."""

    status: int
    line: str | None


def one_line(text: str) -> str:
    """``text`` with every run of whitespace, newlines included, collapsed to one space."""
    return " ".join(text.split())


def _is_known_run_failure(exc: BaseException) -> bool:
    for module, name in _RUN_FAILURES:
        cls = getattr(sys.modules.get(module), name, None)
        if isinstance(cls, type) and isinstance(exc, cls):
            return True
    return False


def failure(exc: BaseException) -> Failure:
    """The exit status and error line of ``exc``: the table in this module's docstring.

    Parameters
    ----------
    exc : BaseException
        What ended the command, click's own exceptions included.

    Returns
    -------
    Failure
        The status, and the one line to print (``None`` for a plain exit, e.g. ``--help``).
    """
    if isinstance(exc, click.exceptions.Exit):
        return Failure(exc.exit_code, None)
    if isinstance(exc, SystemExit):
        if exc.code is None or isinstance(exc.code, int):
            return Failure(exc.code or EXIT_OK, None)
        return Failure(EXIT_RUN_FAILED, PREFIX + one_line(str(exc.code)))
    if isinstance(exc, click.UsageError):
        hint = f" (see '{exc.ctx.command_path} --help')" if exc.ctx is not None else ""
        return Failure(EXIT_BAD_INPUT, PREFIX + one_line(exc.format_message()) + hint)
    if isinstance(exc, click.Abort | KeyboardInterrupt):
        return Failure(EXIT_INTERRUPTED, PREFIX + "interrupted")
    if isinstance(exc, click.ClickException):  # e.g. click.FileError: a file argument that cannot be opened
        return Failure(EXIT_BAD_INPUT, PREFIX + one_line(exc.format_message()))
    if isinstance(exc, BenchError):
        return Failure(exc.exit_status, PREFIX + one_line(str(exc) or type(exc).__name__))
    if isinstance(exc, ModuleNotFoundError) and (exc.name or "").split(".")[0] in OPTIONAL_DEPENDENCIES:
        return failure(MissingDependency(exc.name.split(".")[0], "this command"))
    if _is_known_run_failure(exc):
        return Failure(EXIT_RUN_FAILED, PREFIX + one_line(str(exc) or type(exc).__name__))
    # Anything else raised while a command ran is a failed run, not a usage error: a bare ValueError
    # here is a numerical failure or a bug, so the line names its type.
    message = one_line(str(exc))
    return Failure(EXIT_RUN_FAILED, f"{PREFIX}{type(exc).__name__}" + (f": {message}" if message else "")
                   + f" (set {TRACEBACK_ENV}=1 for the traceback)")


def report(exc: BaseException) -> int:
    """Print the error line of ``exc`` to stderr and return its exit status."""
    f = failure(exc)
    if f.status == EXIT_RUN_FAILED and os.environ.get(TRACEBACK_ENV):
        traceback.print_exception(exc)
    if f.line is not None:
        click.echo(f.line, err=True)
    return f.status


class ContractGroup(click.Group):
    """A click group whose :meth:`main` keeps the exit contract for its whole command tree.

    ``main(standalone_mode=True)`` (the default, also what ``CliRunner.invoke`` uses) exits with the
    status; ``standalone_mode=False`` returns it. A command ends with a status of its own through
    ``ctx.exit(status)``.
    """

    def main(self, args: Sequence[str] | None = None, prog_name: str | None = None,
             complete_var: str | None = None, standalone_mode: bool = True, **extra: Any) -> int:
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
            status = rv if isinstance(rv, int) and not isinstance(rv, bool) else EXIT_OK
        except click.exceptions.NoArgsIsHelpError as exc:  # the bare group: its help, as for --help
            click.echo(exc.ctx.get_help())
            status = EXIT_OK
        except BaseException as exc:  # noqa: B036 - the contract covers every way a command can end
            status = report(exc)
        if standalone_mode:
            sys.exit(status)
        return status

