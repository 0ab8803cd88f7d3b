"""The `semvo` command line: thin wiring of the library; every SemvoError becomes one line, exit 1.

Each command family's module adds its commands' parsers and handlers (`add_commands`); `main`
parses and calls the handler of the command given.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys

from semvo import __version__
from semvo.cli import camera, convert, evaluate, info, runs, segment, simulate
from semvo.cli.common import Commands, Handler, quiet_parent
from semvo.errors import SemvoError, describe_error

DESCRIPTION = """\
semvo: semantic visual odometry for panoramic annular lens (PAL) cameras.

Features are tracked on the raw annular image, turned into bearing vectors by the camera model,
and matches whose semantic labels disagree across frames are rejected as outliers.
Run `semvo COMMAND --help` for the options and an example of each command."""

EPILOG = """\
examples:
  semvo info sequences/sample
  semvo run sequences/sample --semantics gt
  semvo calib ../shared/data/pal_calib/lfvio_pal_calib_results.txt --to calib.yaml
  semvo unfold frame.png --calib calib.yaml -o panorama.png --width 2048
  semvo fold panorama.png --calib calib.yaml -o annular.png"""

FAMILIES = (info, camera, simulate, runs, convert, evaluate, segment)
"""The modules of the command families, in the order `semvo --help` lists their commands."""


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, Handler]]:
    """The `semvo` parser and the handler of each of its commands, by command name."""
    quiet = quiet_parent()
    parser = argparse.ArgumentParser(
        prog="semvo",
        description=DESCRIPTION,
        epilog=EPILOG,
        parents=[quiet],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"semvo {__version__}")
    commands = Commands(parser, quiet)
    for family in FAMILIES:
        family.add_commands(commands)
    return parser, commands.handlers


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the main thread is, as Ctrl-C raises KeyboardInterrupt: a command
    ends the same way for both (a run keeps its poses so far and says why it stopped)."""


def _raise_terminated(signum, frame) -> None:
    raise Terminated("stopped by SIGTERM")


def _silence_opencv() -> None:
    """OpenCV logs its own warnings for unreadable files; semvo reports them as one clear line."""
    import cv2

    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)


def main(argv: list[str] | None = None) -> int:
    """Run `semvo` with `argv` (default: sys.argv[1:]); returns the exit code."""
    parser, handlers = build_parser()
    args = parser.parse_args(argv)
    quiet = getattr(args, "quiet", False)
    logging.basicConfig(level=logging.WARNING if quiet else logging.INFO, format="%(message)s")
    _silence_opencv()
    previous_sigterm = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        return handlers[args.command](args, quiet=quiet)
    except BrokenPipeError:  # e.g. `semvo info SEQ | head`: the reader left, nothing to report
        sys.stdout = open(os.devnull, "w")
        return 0
    except (SemvoError, OSError) as exc:  # bad input, or the file system refused (full disk, ...)
        print(f"semvo {args.command}: error: {describe_error(exc)}", file=sys.stderr)
        return 1
    except Terminated:
        print(f"semvo {args.command}: terminated (SIGTERM)", file=sys.stderr)
        return 128 + signal.SIGTERM
    except KeyboardInterrupt:
        print(f"semvo {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous_sigterm)
