"""The ``swarm-des`` command.

``swarm-des run NAME [flags]`` runs a registered scenario; ``replay``, ``sweep`` and
``report`` are the kernel's own commands; others (``network`` ...) are registered as entry
points, so the kernel imports no protocol. Every error is one line on stderr and exit code
2; Ctrl-C is "swarm-des: interrupted" and exit code 130, at any moment.

Only the standard library is imported at module level, so that Ctrl-C in the first
instant still meets the handler in :func:`main`.
"""

from __future__ import annotations

import json
import os
import signal
import sys
from collections.abc import Sequence
from typing import Any

__all__ = ["main"]


def _progress(quiet: bool) -> Any:
    if quiet:
        return None
    tty = sys.stderr.isatty()

    def report(sim_time: float, wall_s: float) -> None:
        if wall_s < 2.0:
            return  # only runs that take more than a couple of seconds report
        end = "\r" if tty else "\n"
        sys.stderr.write(f"[swarm-des] sim t={sim_time:9.2f} s  wall {wall_s:6.1f} s{end}")
        sys.stderr.flush()

    return report


def _print_summary(summary: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(summary, sort_keys=True, allow_nan=False))
        return
    width = max((len(k) for k in summary), default=0)
    for key, value in summary.items():
        if isinstance(value, dict | list):
            value = json.dumps(value)
        print(f"{key:<{width}}  {value}")


class _Terminated(BaseException):
    """SIGTERM, raised like Ctrl-C so that every ``finally`` cleans up."""


def _on_sigterm(_signum: int, _frame: Any) -> None:
    raise _Terminated


#: How long after a swallowed signal exception it is raised again (seconds).
REDELIVER_S = 0.002


def _redeliver_swallowed(hook_args: Any, previous: Any = sys.__unraisablehook__) -> None:
    """``sys.unraisablehook``: a signal's exception that Python swallowed, raised again soon.

    A signal's handler raises in whatever code runs at that instant; inside a weakref
    callback or a ``__del__`` (an import's module lock, for one) Python cannot propagate
    it, prints "Exception ignored ... Traceback" and carries on, so Ctrl-C or SIGTERM was
    lost. SIGALRM, a moment later, raises the same exception again in the main flow.
    Anything else goes to ``previous`` (the default hook) unchanged."""
    kind = hook_args.exc_type
    if kind is None or not issubclass(kind, KeyboardInterrupt | _Terminated):
        previous(hook_args)
        return

    def again(_signum: int, _frame: Any) -> None:
        raise kind

    signal.signal(signal.SIGALRM, again)
    signal.setitimer(signal.ITIMER_REAL, REDELIVER_S)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``swarm-des``; returns the exit code."""
    in_process = argv is not None  # the console script passes none
    argv = list(sys.argv[1:] if argv is None else argv)
    installed = False
    try:
        if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
            signal.signal(signal.SIGTERM, _on_sigterm)
            installed = True
    except ValueError:
        pass  # not the main thread (called from a thread): leave signals alone
    hook = sys.unraisablehook
    if installed:
        sys.unraisablehook = _redeliver_swallowed
    try:
        return _guarded_main(argv, hold_at_end=installed and not in_process)
    finally:
        if installed and in_process:  # from Python (tests, notebooks): leave them as they were
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            sys.unraisablehook = hook


def _guarded_main(argv: list[str], hold_at_end: bool = False) -> int:
    """:func:`main` without the signal set-up: one line and an exit code for every error.

    With ``hold_at_end`` (the console script), Ctrl-C and SIGTERM are ignored once the
    command has done its work: the interpreter's tear-down (joining a sweep's worker pool
    takes a tenth of a second) restores the default handlers, and a signal then ended the
    process by SIGINT after its output was complete. Now the exit code is the command's."""
    try:
        code = _main(argv)
        sys.stdout.flush()  # a full disk or a closed pipe shows here, not at exit
        if hold_at_end:
            _hold_signals()
        return code
    except KeyboardInterrupt:
        print("swarm-des: interrupted", file=sys.stderr)
        return 130
    except _Terminated:
        print("swarm-des: terminated", file=sys.stderr)
        return 143
    except OSError as exc:  # a closed pipe, a full disk: one line, not a traceback
        _silence_stdout()
        where = exc.filename if exc.filename else "output"
        _say(f"swarm-des: error: cannot write {where}: {exc.strerror or exc}")
        return 2


def _hold_signals() -> None:
    """Ignore SIGINT and SIGTERM for the rest of the process.

    Ignored, not blocked: a mask is the main thread's only, and a thread still alive in
    the tear-down (a sweep's pool manager) would take the signal; and the interpreter's
    tear-down restores the default action of every signal with a Python handler, but
    leaves an ignored one ignored. (A signal that arrived just before is still handled:
    ``signal.signal`` runs pending handlers first, so it is reported as an interruption.)"""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


def _silence_stdout() -> None:
    # Python flushes stdout again at exit; point it at /dev/null so that flush is quiet.
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def _say(line: str) -> None:
    try:
        print(line, file=sys.stderr)
    except OSError:
        pass


def _main(argv: list[str]) -> int:
    from swarm_des.commands import add_kernel_commands
    from swarm_des.errors import SwarmDESError
    from swarm_des.runner import UsageError, build_registry

    try:
        # `run NAME` loads only that scenario's module: a run starts seconds sooner
        only = argv[1] if argv[:1] == ["run"] and len(argv) > 1 else None
        if only is not None and (only.startswith("-") or only not in _scenario_names()):
            only = None
        reg = build_registry(add_kernel_commands, only=only, commands=only is None)
        if argv[:1] == ["sweep"]:  # other flags are the runs' fixed settings
            args, unknown = reg.parser.parse_known_args(argv)
            args.unknown_words = unknown
        else:
            args = reg.parser.parse_args(argv)
        if args.command == "run":
            return _run(argv, reg)
        if hasattr(args, "kernel_command"):
            return args.kernel_command(args)
        return reg.commands[args.command].run(args)
    except UsageError as exc:
        _say(f"swarm-des: error: {exc}")
        return 2
    except SwarmDESError as exc:
        _say(f"swarm-des: error: {exc}")
        return 2


def _scenario_names() -> set[str]:
    from importlib.metadata import entry_points

    return {ep.name for ep in entry_points(group="swarm_des.scenarios")}


def _run(argv: list[str], reg: Any) -> int:
    from swarm_des.outputs import RunFolder
    from swarm_des.runner import execute, prepare

    p = prepare(argv, reg)
    args = p.args
    folder = RunFolder(args.out, force=args.force) if args.out is not None else None
    try:
        outcome = execute(p, progress=_progress(args.quiet), folder=folder)
        if folder is not None:
            folder.commit()
    finally:
        if folder is not None:
            folder.discard()  # no-op after a commit; an interrupted run leaves nothing
    if not args.quiet and sys.stderr.isatty():
        sys.stderr.write("\n")
    _print_summary(outcome.summary, args.json)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
