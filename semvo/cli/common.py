"""What every command family of the `semvo` CLI shares: the -q option and the registry that
adds a command's subparser together with its handler (the dispatch table)."""

from __future__ import annotations

import argparse
from collections.abc import Callable

Handler = Callable[..., int]
"""A command's implementation: `handler(args, quiet=...)` with the parsed arguments; returns
the exit code, raises SemvoError (or OSError) for what the user can fix."""


def quiet_parent() -> argparse.ArgumentParser:
    """The parent parser of `-q/--quiet` (absent from the namespace unless given)."""
    parent = argparse.ArgumentParser(add_help=False)
    parent.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        default=argparse.SUPPRESS,
        help="print only results and errors (no progress bars), for scripts",
    )
    return parent


class Commands:
    """The subcommands of the `semvo` parser and the handler of each, by command name."""

    def __init__(self, parser: argparse.ArgumentParser, quiet: argparse.ArgumentParser):
        self._subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
        self._quiet = quiet
        self.handlers: dict[str, Handler] = {}

    def add(self, name: str, help_text: str, example: str, handler: Handler) -> argparse.ArgumentParser:
        """A command with -q, `help_text` as its description and `example` below its options;
        returns its parser, for the command's own arguments."""
        return self.add_parser(
            name,
            handler,
            help=help_text,
            description=help_text,
            parents=[self._quiet],
            epilog=f"example:\n  {example}",
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )

    def add_parser(self, name: str, handler: Handler, **parser_options) -> argparse.ArgumentParser:
        """A command whose parser takes `parser_options` (those of argparse.ArgumentParser) as given."""
        self.handlers[name] = handler
        return self._subparsers.add_parser(name, **parser_options)


def add_forwarding(commands: Commands, name: str, handler: Handler, help_text: str) -> None:
    """A command whose every word, --help included, goes to another program's parser (the
    handler's `args.args`): no word starts with NUL, so none is taken as an option here."""
    parser = commands.add_parser(name, handler, help=help_text, add_help=False, prefix_chars="\0")
    parser.add_argument("args", nargs=argparse.REMAINDER)


def add_ransac_seeds(parser: argparse.ArgumentParser, help_text: str) -> None:
    """`--ransac-seeds SEED...` (default 0 1): the odometry's seeds to run each configuration with."""
    parser.add_argument("--ransac-seeds", type=int, nargs="+", default=[0, 1], metavar="SEED", help=help_text)
