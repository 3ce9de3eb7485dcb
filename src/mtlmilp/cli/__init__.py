"""The ``mtlmilp`` command line: one module per subcommand, each with ``register(subparsers)``.

To add a subcommand, write ``cli/NAME.py`` with ``register(subparsers)`` (which adds its
parser and sets ``func=run``, ``run(args) -> int``) and add ``"NAME"`` to :data:`SUBCOMMANDS`.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import stat
import sys
import tempfile
from typing import Sequence

from ..errors import MtlMilpError, SolverError, SolverOptionsError

#: Subcommand modules, in the order ``--help`` lists them.
SUBCOMMANDS = ["solve", "rhc", "serve", "bench", "demo", "show", "sweep"]

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_BAD_INPUT = 2
EXIT_INFEASIBLE = 3
EXIT_TIME_LIMIT = 4
EXIT_SOLVER_ERROR = 5
EXIT_NOT_FOUND = 6
#: Ctrl-C: what a shell reports for a process stopped by SIGINT.
EXIT_INTERRUPTED = 128 + 2
#: A reader closed the pipe (``mtlmilp ... | head``): what a shell reports for a process killed by SIGPIPE.
EXIT_BROKEN_PIPE = 128 + 13

EXIT_CODES_HELP = """exit codes:
  0  success (optimal, or feasible when a limit stopped the search)
  1  internal error (a bug in mtlmilp; one line on stderr, MTLMILP_TRACEBACK=1 shows the traceback)
  2  bad input (unreadable or invalid scenario, bad option); one line on stderr
  3  infeasible: no trajectory satisfies the formula with the required robustness
  4  time limit reached without any solution
  5  solver error (or a solution that failed the robustness/dynamics re-check)
  6  no solution found, nothing proven (status not_found: critical outside the G/& fragment,
     or stopped by its iteration budget, or --continuous-time whose sufficient condition is
     infeasible while the sampled problem is feasible); the problem may be feasible
  130 interrupted (Ctrl-C): the best plan found so far is printed, no output file is written
  141 the reader of standard output went away (`| head -1`) and the run succeeded: the files asked
      for (--json PATH, --plot, --animate) are still written. A run whose status has a code of its
      own (2-6) exits with that code, closed pipe or not: the status is what a script branches on"""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors: ``mtlmilp: error: ...`` and exit code 2."""

    def error(self, message: str):  # noqa: D102 - argparse API
        self.exit(EXIT_BAD_INPUT, f"mtlmilp: error: {message} (see `{self.prog} --help`)\n")


def build_parser(commands: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser with the subcommands ``commands`` (default: all of :data:`SUBCOMMANDS`)."""
    from .. import __version__

    parser = _Parser(
        prog="mtlmilp",
        description="Optimal controller synthesis from MTL specifications with MILP.",
        epilog=EXIT_CODES_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"mtlmilp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in SUBCOMMANDS if commands is None else commands:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def _named_command(argv: Sequence[str]) -> list[str] | None:
    """``[NAME]`` when the first word of ``argv`` is a subcommand, else ``None`` (all of them).

    Registering a subcommand imports what its options list (plants, campaigns, ...): ``mtlmilp solve``
    registers only itself, which keeps its start-up short.  The top-level options take no value, so
    the first word that is not an option is the subcommand.
    """
    first = next((a for a in argv if not a.startswith("-")), None)
    return [first] if first in SUBCOMMANDS else None


class Report:
    """What a subcommand prints, where a reader that went away (``| head -1``) stops nothing else.

    ``solve`` and ``rhc`` print their summary before they write the files asked for (``--json PATH``,
    ``--plot``, ``--animate``).  A closed pipe used to raise there and lose those files (issue 27);
    here it is remembered, the stream is pointed at ``/dev/null`` (so that no later write or the
    final flush raises again), later lines to it are dropped, and :meth:`exit_code` then reports
    the closed pipe (:data:`EXIT_BROKEN_PIPE`) once the files are written.
    """

    def __init__(self) -> None:
        self._closed: list = []

    @property
    def closed(self) -> bool:
        """A stream this report printed to had lost its reader."""
        return bool(self._closed)

    def print(self, text: str, file=None) -> None:
        """``print(text, file=file)`` (default stdout), unless ``file``'s reader has gone."""
        file = sys.stdout if file is None else file
        if any(f is file for f in self._closed):
            return
        try:
            print(text, file=file)
        except BrokenPipeError:
            self._closed.append(file)
            _point_at_devnull(file)

    def exit_code(self, code: int) -> int:
        """``code``, or :data:`EXIT_BROKEN_PIPE` when a reader went away from a successful run (:func:`after_closed_pipe`)."""
        return after_closed_pipe(code) if self._closed else code


def after_closed_pipe(code: int) -> int:
    """The exit code of a run whose stdout lost its reader: :data:`EXIT_BROKEN_PIPE` for a success (as ``| head``
    shows for Unix tools: the output was cut), else the run's own code (infeasible, time limit, ...), which
    says more about the run than the pipe does; the files asked for are written either way."""
    return EXIT_BROKEN_PIPE if code == EXIT_OK else code


def write_record(record: dict, scenario, destination: str, report: Report | None = None) -> None:
    """Write a result's JSON record (with the scenario's name and source) to a file, or stdout for ``-``."""
    import json

    record = {**record, "scenario": {"name": scenario.name, "source": scenario.source}}
    text = json.dumps(record, indent=2)
    if destination == "-":
        (report or Report()).print(text)
    else:
        with atomic_output(destination) as tmp:
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.write(text + "\n")


def _plain_write_mode(destination: str) -> int:
    """The permission bits ``open(destination, "w")`` would leave: the existing file's, else 0666 less the umask."""
    try:
        return stat.S_IMODE(os.stat(destination).st_mode)
    except OSError:
        umask = os.umask(0o022)  # reading the umask means setting it: put it back at once
        os.umask(umask)
        return 0o666 & ~umask


@contextlib.contextmanager
def atomic_output(destination: str):
    """A temporary path next to ``destination``, renamed onto it when the block ends without an error.

    An interrupted write (Ctrl-C, SIGTERM, a full disk) leaves the old file or none, never half a file.
    The file gets the mode a plain ``open(destination, "w")`` gives (the old file's, else 0666 less the
    umask), not the temporary file's private 0600.
    """
    folder, name = os.path.split(os.path.abspath(destination))
    base, suffix = os.path.splitext(name)
    fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=f".part{suffix}", dir=folder)
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, _plain_write_mode(destination))
        os.replace(tmp, destination)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def with_objective(scenario, kind: str | None):
    """``scenario`` with its problem's objective kind replaced by ``--objective KIND`` (``None``: unchanged).

    The scenario's ``penalty`` / ``rho_max`` stay when the kind is the scenario's own.
    """
    from dataclasses import replace

    if kind is None or kind == scenario.problem.objective.kind:
        return scenario
    return replace(scenario, problem=scenario.problem.with_objective(kind))


def add_objective_option(parser) -> None:
    """The ``--objective`` option of ``solve`` and ``rhc``."""
    from ..objective import OBJECTIVE_KINDS

    parser.add_argument("--objective", choices=OBJECTIVE_KINDS, default=None,
                        help="what to optimise (default: the scenario's [objective] kind, else l1): "
                             "l1 or quadratic input cost subject to robustness >= rho_d, or max_robustness")


#: Image formats PIL's GIF/animation writer takes (``--animate``).
ANIMATION_SUFFIXES = (".gif", ".webp", ".png")


def check_output(path: str | None, option: str, suffixes: tuple[str, ...] | None = None) -> str | None:
    """Why ``path`` cannot be written by ``option`` (a one-line message), or ``None`` when it can.

    Checked before any solving, so that a typo in an output path does not cost a whole solve:
    the folder must exist, and the extension must be one of ``suffixes`` (``None``: any).
    """
    import os
    from pathlib import Path

    if path is None or path == "-":
        return None
    target = Path(path)
    if target.is_dir():
        return f"{option} {path}: is a folder, give a file name"
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        return f"{option} {path}: the folder {folder} does not exist"
    if not os.access(folder, os.W_OK):
        return f"{option} {path}: the folder {folder} is not writable"
    if suffixes is not None and target.suffix.lower() not in suffixes:
        return (f"{option} {path}: unsupported file type {target.suffix or '(none)'!r}, "
                f"use one of {', '.join(x for x in suffixes if x)}")
    return None


def plot_suffixes() -> tuple[str, ...]:
    """The file extensions matplotlib can save a figure as (``--plot``; none at all means PNG)."""
    from matplotlib.figure import Figure

    return ("", *sorted(f".{ext}" for ext in Figure().canvas.get_supported_filetypes()))


def warn_unused_regions(scenario) -> None:
    """One warning line on stderr per region of the scenario that no formula reads."""
    for name in scenario.unused_regions:
        print(f"mtlmilp: warning: region '{name}' is not used by the formula of {scenario.name}", file=sys.stderr)


def error(message: object) -> None:
    """Print the one-line error the CLI uses for every failure."""
    print(f"mtlmilp: error: {' '.join(str(message).split())}", file=sys.stderr)


def _point_at_devnull(stream) -> None:
    """Point ``stream``'s file descriptor at ``/dev/null``: what is still buffered for a closed pipe goes nowhere."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, stream.fileno())
        finally:
            os.close(devnull)
    except (OSError, ValueError):  # already closed or not a real file: nothing left to flush
        pass


def _closed_pipe() -> int:
    """The reader of stdout went away (``| head -3``, ``| true``): stop quietly, as Unix tools do.

    Standard output is pointed at ``/dev/null`` so that the interpreter's final flush does not
    raise a second ``BrokenPipeError`` ("Exception ignored ...") on the way out.
    """
    _point_at_devnull(sys.stdout)
    return EXIT_BROKEN_PIPE


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (see :data:`EXIT_CODES_HELP`)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(_named_command(argv))
    try:
        args = parser.parse_args(argv)
    except BrokenPipeError:  # --help into a closed pipe
        return _closed_pipe()
    except SystemExit as exc:  # --help, --version, usage errors
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_BAD_INPUT
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    try:
        code = int(args.func(args))
        try:
            sys.stdout.flush()  # a block-buffered summary meets a closed pipe here, after the files are written
        except BrokenPipeError:
            _closed_pipe()  # points stdout at /dev/null
            return after_closed_pipe(code)
        return code
    except BrokenPipeError:  # a write no Report guarded: the run's status is not known here
        return _closed_pipe()
    except SolverOptionsError as exc:
        error(exc)
        return EXIT_BAD_INPUT
    except SolverError as exc:
        error(exc)
        return EXIT_SOLVER_ERROR
    except MtlMilpError as exc:
        error(exc)
        return EXIT_BAD_INPUT
    except OSError as exc:  # FileNotFoundError, PermissionError, ...
        error(f"{exc.strerror or exc}: {exc.filename}" if getattr(exc, "filename", None) else exc)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        error("interrupted")
        return EXIT_INTERRUPTED
    except MemoryError:
        error("out of memory: the problem is too large (a shorter horizon or a smaller system may fit)")
        return EXIT_INTERNAL
    except Exception as exc:  # noqa: BLE001 - a bug of ours: still one line, never a traceback
        if os.environ.get("MTLMILP_TRACEBACK"):
            raise
        error(f"internal error: {type(exc).__name__}: {exc} (this is a bug in mtlmilp; "
              "set MTLMILP_TRACEBACK=1 to see the traceback)")
        return EXIT_INTERNAL
