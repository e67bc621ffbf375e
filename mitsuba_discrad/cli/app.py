"""The ``discrad`` command group: its error contract, JSON output and progress bars.

Contract (kept stable): ``--json`` prints exactly one JSON object on stdout, human-readable progress
goes to stderr; exit 0 on success, 2 on a user error (one ``error: ...`` line on stderr, no
traceback), 1 on an internal error.

Library errors are user errors.  A :class:`~mitsuba_discrad.errors.ParameterError` names the
library's parameter; its message is rewritten here with the flag that sets it (:func:`flag`).
The commands live in the sibling modules and are registered on :data:`main` by the package.
"""

from __future__ import annotations

import gc
import json
import os
import sys
import warnings

import click

from ..errors import DiscradError, ParameterError
from ..files import jsonable
from ..runtime import BackendError

EXIT_USER = 2

#: library parameter -> CLI flag, where it is not ``--`` + the name with dashes
FLAGS = {"fmt": "--format", "kind": "--integrator", "out_exr": "-o"}


class UserError(click.ClickException):
    """A user error: exit code 2, one ``error: ...`` line on stderr."""

    exit_code = EXIT_USER

    def show(self, file=None):
        click.echo(f"error: {self.format_message()}", err=True)


def flag(param: str) -> str:
    """The CLI flag that sets the library parameter ``param`` (``transfer_radius`` ->
    ``--transfer-radius``, ``fmt`` -> ``--format``)."""
    return FLAGS.get(param, "--" + param.replace("_", "-"))


def emit(obj: dict, as_json: bool, human) -> None:
    """Print ``obj`` as one JSON object (``as_json``), else call ``human(obj)``."""
    if as_json:
        click.echo(json.dumps(obj, default=jsonable))
    else:
        human(obj)


class DiscradGroup(click.Group):
    """Turns library errors into the CLI's exit codes (parameters named by their flags)."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except click.UsageError as ex:  # a bad flag or value: one error line too, no usage dump
            if isinstance(ex, UserError):
                raise
            raise UserError(ex.format_message()) from None
        except ParameterError as ex:
            raise UserError(ex.message(flag)) from None
        except (DiscradError, BackendError) as ex:
            raise UserError(str(ex)) from None


@click.group(cls=DiscradGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="mitsuba-discrad")
def main():
    """Discrete radiosity for Mitsuba 3: solve, render, compare against path tracing.

    SCENE is a Mitsuba XML file or the name of a bundled scene (e.g. cornell-box).
    """
    warnings.filterwarnings("default")
    log_to_stderr()
    if is_process_command():
        quick_exit_gc()


def is_process_command() -> bool:
    """True when this process is the ``discrad`` command (its ``argv[0]``), not a program that
    calls :data:`main` (tests through click's runner, scripts)."""
    name = os.path.basename(sys.argv[0] if sys.argv else "")
    return name.removesuffix(".exe") == "discrad"


def quick_exit_gc() -> None:
    """Keep the cyclic garbage collector off the objects of the imports, now and at exit.

    ``gc.freeze()`` moves every object tracked so far (the modules of Mitsuba, numba, scipy:
    about 150 000 objects) to a permanent generation that collections skip: the command's own
    collections then look at its own objects only, and the full collections of the interpreter's
    shutdown (about 0.4 s of the command's wall time on the Cornell box, issue 14) find
    almost nothing to walk.  Called once per process, by the ``discrad`` command only: its
    process ends with the command, so nothing frozen has to be collected (memory that
    reference counting frees is freed as ever).
    """
    if getattr(quick_exit_gc, "done", False):
        return
    quick_exit_gc.done = True
    gc.freeze()
    import atexit

    atexit.register(gc.freeze)


_APPENDER = []  # keeps the appender alive while Mitsuba holds it


def log_to_stderr() -> None:
    """Send Mitsuba's log to stderr, so that ``--json`` keeps stdout to its one object."""
    import sys

    import mitsuba as mi

    class StderrAppender(mi.Appender):
        def append(self, level, text):
            print(text, file=sys.stderr)

        def log_progress(self, progress, name, formatted, eta, ptr=None):
            pass

    logger = mi.logger() if hasattr(mi, "logger") else mi.Thread.thread().logger()
    if logger is None:
        return
    logger.clear_appenders()
    _APPENDER[:] = [StderrAppender()]
    logger.add_appender(_APPENDER[0])


class Progress:
    """A rich progress display on stderr, one bar per pipeline stage."""

    def __init__(self, enabled: bool = True):
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn
        from rich.progress import Progress as RichProgress

        self.enabled = enabled
        self.bar = RichProgress(
            TextColumn("{task.description:28s}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
            console=Console(stderr=True), disable=not enabled, transient=False)
        self.task = None

    def __enter__(self):
        self.bar.__enter__()
        return self

    def __exit__(self, *exc):
        return self.bar.__exit__(*exc)

    def stage(self, name: str, total: int) -> None:
        if self.task is not None:
            self.bar.update(self.task, completed=self.bar.tasks[self.task].total)
        self.task = self.bar.add_task(name, total=total, info="")

    def advance(self, n: int = 1, **info) -> None:
        text = " ".join(f"{k} {v:.2e}" if isinstance(v, float) else f"{k} {v}"
                        for k, v in info.items())
        self.bar.update(self.task, advance=n, info=text)
