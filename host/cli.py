"""The ``host`` command: read recorder cards, talk to the recorder, simulate flights.

Each sub-command is a module of ``host.commands`` defining ``NAME``, ``HELP``,
``add_arguments(parser)`` and ``run(args) -> int``; ``EXAMPLES`` (optional)
holds the example lines of its help. Exit codes: 0 ok, 1 bad input or
failure, 2 usage, 130 interrupted (Ctrl-C).

Every expected failure ends as one line on stderr, ``host CMD: error: ...``:
usage mistakes (with a pointer to ``--help``), I/O and permission errors,
text that is not UTF-8, Ctrl-C at any moment (while the numerical libraries
are still being imported too). Anything else is a bug: one line naming the
exception, the traceback with ``-vv``.

Only light modules are imported at the top of this file, so an interrupt
while Python starts the command meets the handler ``main`` installs.
"""

from __future__ import annotations

import os
import signal
import sys

from host import __version__

# Sub-command name -> module. Modules are imported only when listed here, so a
# command whose module fails to import reports that instead of breaking all.
COMMANDS = {
    "ingest": "host.commands.ingest",
    "simulate": "host.commands.simulate",
    "optimize": "host.commands.optimize",
    "synth": "host.commands.synth",
    "devices": "host.commands.devices",
    "status": "host.commands.status",
    "pull": "host.commands.pull",
    "stream": "host.commands.stream",
    "rm": "host.commands.rm",
    "start": "host.commands.start",
    "stop": "host.commands.stop",
    "rate": "host.commands.rate",
}

DESCRIPTION = """\
Tools for the disc flight data recorder: read its cards (or another
recorder's CSV log) into flights with spin, wobble and release state; talk to
the recorder over USB serial; simulate flights.

A typical session: `host status` (is the recorder there and recording?),
`host pull -o card/` (copy its card files), `host ingest card/LOG00001.TXT -o
out/` (the flights: a table here, CSV/JSON/plots in out/). `host CMD --help`
gives each command's options and examples.

exit codes: 0 ok, 1 bad input or failure, 2 usage mistake, 130 interrupted."""

#: one example per command for ``host --help`` (the command's own help has more)
EXAMPLES = {
    "ingest": "host ingest examples/card.txt -o out",
    "simulate": "host simulate --speed 20 --spin -50 --launch-angle 10 --pitch 10",
    "optimize": "host optimize --speed 20 --spin -50",
    "synth": "host synth -o session.txt --throws 5",
    "devices": "host devices",
    "status": "host status",
    "pull": "host pull -o card/",
    "stream": "host stream --duration 5 -o live.txt",
    "rm": "host rm LOG00001.TXT",
    "start": "host start",
    "stop": "host stop",
    "rate": "host rate 100",
}


#: commands whose numerical work is many small fits: numpy's OpenBLAS on one thread
#: (its idle threads spin between the small calls: `host ingest` of the example card
#: took 1.2-1.4 s CPU with one thread and 2.0 s with the default, same results), and
#: ``ingest --jobs`` workers do not compete with each other's BLAS threads
SINGLE_THREADED_BLAS = ("ingest",)


def _single_threaded_blas() -> None:
    """OPENBLAS_NUM_THREADS=1 unless the user set it; only before numpy is loaded (the
    library reads it then), so an in-process caller that already has numpy keeps its own."""
    if "numpy" not in sys.modules:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _interrupted_early(_signum, _frame) -> None:
    """SIGINT while the command is being imported or parsed: nothing is written
    yet, so leave at once with one line (no KeyboardInterrupt traceback from
    inside an import)."""
    os.write(2, b"host: interrupted\n")
    os._exit(130)


def _examples_epilog(name: str | None = None, lines: tuple[str, ...] = ()) -> str:
    if name is None:
        w = max(map(len, EXAMPLES))
        rows = [f"  {k:<{w}}  {v}" for k, v in EXAMPLES.items()]
        return "examples:\n" + "\n".join(rows)
    return ("examples:\n" + "\n".join(f"  {ln}" for ln in lines)) if lines else ""


def _parser_class():
    import argparse
    import re

    value_like = re.compile(r"-(\d|\.\d|inf\b|nan\b|[xyz](,|$))", re.IGNORECASE)

    class _Parser(argparse.ArgumentParser):
        """ArgumentParser that raises instead of exiting (main returns 2) and takes
        values starting with '-' (``--mount -x,+y,+z``, ``--spin -50``,
        ``--spin-range -5,1e308``) as values, not as unknown options."""

        def error(self, message: str):
            raise UsageError(f"{self.prog}: error: {message} (see '{self.prog} --help')")

        def parse_args(self, args=None, namespace=None):
            """As argparse's, but unrecognized words are named with the sub-command
            they were given to ("host ingest: error: ...", not "host: error: ...")."""
            ns, extra = self.parse_known_args(args, namespace)
            if extra:
                cmd = getattr(ns, "command", None)
                prog = f"{self.prog} {cmd}" if cmd and " " not in self.prog else self.prog
                raise UsageError(f"{prog}: error: unrecognized arguments: {' '.join(extra)} "
                                 f"(see '{prog} --help')")
            return ns

        def _parse_optional(self, arg_string: str):
            if value_like.match(arg_string) and arg_string not in self._option_string_actions:
                return None
            return super()._parse_optional(arg_string)

    return argparse, _Parser


class UsageError(Exception):
    """A command-line mistake; the text is the one line to print."""


_UsageError = UsageError  # the old name


def build_parser(only: str | None = None):
    """The parser; with ``only`` (a command name) just that command's module is
    imported (the others stay stubs), so a quick command like ``host status``
    does not wait for the numerical libraries the flight commands load."""
    import importlib

    argparse, parser_class = _parser_class()
    parser = parser_class(prog="host", description=DESCRIPTION, epilog=_examples_epilog(),
                          formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"host {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="more log output (-vv: debug, and the traceback of a bug)")
    parser.add_argument("-q", "--quiet", action="store_true", help="only errors on stderr")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=parser_class)
    for name, modname in COMMANDS.items():
        if only is not None and name != only:
            sub.add_parser(name)
            continue
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name == modname:
                continue  # command not built yet
            raise
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP,
                           epilog=_examples_epilog(name, tuple(getattr(mod, "EXAMPLES", ()))),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _setup_logging(args) -> None:
    import logging

    quiet, verbose = bool(getattr(args, "quiet", False)), int(getattr(args, "verbose", 0))
    level = logging.ERROR if quiet else (logging.DEBUG if verbose > 1 else
                                         logging.INFO if verbose else logging.WARNING)
    logging.basicConfig(level=level, format="%(levelname)s: %(message)s", stream=sys.stderr)


def _describe(exc: BaseException) -> str:
    """An expected failure in words: ``FILE: reason`` for the file system."""
    if isinstance(exc, OSError):
        from host.commands._common import describe_os_error
        return describe_os_error(exc)
    if isinstance(exc, UnicodeDecodeError):
        return f"not UTF-8 text (byte {exc.start}: {exc.object[exc.start:exc.start + 1]!r})"
    return str(exc)


def _run_command(args, command: str, console: bool = False) -> int:
    """``args._run(args)`` with every failure turned into one line and an exit code;
    ``console`` (the real command, not a test calling ``main``): numpy's
    RuntimeWarnings are not shown (with -vv they are)."""
    import warnings

    verbose = int(getattr(args, "verbose", 0))
    try:
        with warnings.catch_warnings():
            if console and verbose < 2:  # numpy's RuntimeWarnings are no message for a user
                warnings.simplefilter("ignore", RuntimeWarning)
            code = int(args._run(args))
            sys.stdout.flush()      # a full disc or closed pipe shows here, not at exit
            return code
    except KeyboardInterrupt:
        print(f"host {command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of our output went away (e.g. `| head`): not an error of ours
        try:
            sys.stdout = open(os.devnull, "w")  # left open: flushed and closed at exit
        except OSError:
            pass
        return 0
    except (OSError, UnicodeDecodeError) as exc:
        print(f"host {command}: error: {_describe(exc)}", file=sys.stderr)
        return 1
    except MemoryError:
        print(f"host {command}: error: out of memory", file=sys.stderr)
        return 1
    except Exception as exc:  # a bug: still one line, the traceback only with -vv
        if verbose > 1:
            import traceback
            traceback.print_exc()
        print(f"host {command}: error: internal error: {type(exc).__name__}: {exc} "
              f"(a bug; -vv shows the traceback)", file=sys.stderr)
        return 1


def main(argv: list[str] | None = None) -> int:
    """The ``host`` command; ``argv`` None: the process's own arguments (and its
    SIGINT handling: see ``_interrupted_early``)."""
    console = argv is None
    if console:
        signal.signal(signal.SIGINT, _interrupted_early)
    words = sys.argv[1:] if argv is None else list(argv)
    try:
        first = next((w for w in words if not w.startswith("-")), None)
        command = first if first in COMMANDS else None
        if console and command in SINGLE_THREADED_BLAS:
            _single_threaded_blas()
        try:
            parser = build_parser(command)
            args = parser.parse_args(words)
        except UsageError as exc:
            print(str(exc), file=sys.stderr)
            return 2
        except SystemExit as exc:  # --help and --version
            try:
                sys.stdout.flush()
            except OSError as err:
                print(f"host: error: standard output: {_describe(err)}", file=sys.stderr)
                return 1
            return int(exc.code or 0)
        _setup_logging(args)
        if not getattr(args, "_run", None):
            print("host: error: no COMMAND given (see 'host --help')", file=sys.stderr)
            return 2
        if console:
            preload = getattr(args, "_preload", None)
            if preload is not None:     # still under _interrupted_early
                preload(args)
            signal.signal(signal.SIGINT, signal.default_int_handler)
        try:
            return _run_command(args, args.command, console)
        finally:
            if console:
                signal.signal(signal.SIGINT, _interrupted_early)
    except KeyboardInterrupt:  # only in-process callers (tests) get here
        print("host: interrupted", file=sys.stderr)
        return 130
