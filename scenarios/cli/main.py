"""The ``leafnbv`` entry point: parse, run one job, print; user errors as one line, bugs as tracebacks.

A :class:`~leafnbv.errors.LeafnbvError` (a bad file, a bad value, a vehicle
that does not answer) and an OS error on a path the user gave (missing,
unreadable, a folder, a full disk) are printed as one ``error:`` line with
exit status 2.  Anything else is a bug in leafnbv and keeps its traceback.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
import warnings

from leafnbv.errors import LeafnbvError, LeafnbvWarning


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C: pools are stopped, finished results kept, summaries closed."""


def _on_sigterm(signum, frame):
    raise Terminated()


def _print_table(d: dict, indent: int = 0) -> None:
    pad = " " * indent
    for k, v in d.items():
        if isinstance(v, dict):
            print(f"{pad}{k}:")
            _print_table(v, indent + 2)
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            print(f"{pad}{k}: {len(v)} rows")
        else:
            print(f"{pad}{k}: {v}")


def os_error_line(exc: OSError) -> str | None:
    """``path: reason`` for an OS error about a file or folder; None when it names none (then it is a bug)."""
    if exc.filename is None:
        return None
    where = str(exc.filename) + (f" -> {exc.filename2}" if exc.filename2 else "")
    return f"{where}: {exc.strerror or exc}"


_show_other_warning = warnings.showwarning


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """A :class:`~leafnbv.errors.LeafnbvWarning` as one ``warning:`` line (no source line); others as Python shows them."""
    if issubclass(category, LeafnbvWarning):
        print(f"warning: {message}", file=file or sys.stderr)
    else:
        _show_other_warning(message, category, filename, lineno, file, line)


def main(argv: list[str] | None = None) -> int:
    from leafnbv.scenarios.cli.parser import build_parser

    args = build_parser().parse_args(argv)
    warnings.showwarning = _show_warning
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        result = args.func(args)
    except LeafnbvError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        line = os_error_line(exc)
        if line is None:
            raise
        print(f"error: {line}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        what = "terminated" if isinstance(exc, Terminated) else "interrupted"
        print(f"{what}: results written so far are kept", file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130
    if result is not None:
        if args.json:
            print(json.dumps(result, indent=2, default=str))
        else:
            _print_table(result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
