"""`lerobot-dvrk [--debug] [--quiet] <command> [options]`: one console script, one module per command.

A command module (lerobot_dvrk.cli.<command>) defines its arguments (`add_arguments(parser)`) without
importing torch or LeRobot, so that `--help` and argument mistakes answer at once, and `run(args) -> int`,
which checks what is cheap to check and then imports the code that does the work. Only the chosen
command's module is imported. Every mistake ends in one line on stderr (lerobot_dvrk.cli.errors),
after the traceback with `--debug`.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback
from types import ModuleType

from lerobot_dvrk import __version__
from lerobot_dvrk.cli.errors import CliError, CliParser, UsageError, describe
from lerobot_dvrk.core.progress import close_bars, set_quiet

COMMANDS: dict[str, str] = {
    "synth": "write synthetic trials in the exact raw d-lfd layout",
    "convert": "convert raw d-lfd trials into a LeRobotDataset (v3.0)",
    "convert-bags": "convert dVRK ROS 1 / ROS 2 bags (.bag, .db3, .mcap) into a LeRobotDataset (v3.0)",
    "validate": "check a converted dataset end to end",
    "push": "push a converted dataset to the Hugging Face Hub",
    "train": "lerobot-train with frames served from a frame cache (decoded once at the policy's size)",
    "evaluate": "score a policy offline on held-out episodes",
    "reproduce": "re-run the paper's four experiments",
    "sim": "serve a converted trial as a simulated dVRK on ROS 2 (CRTK topics, six cameras)",
    "import-recording": "rewrite a dvrk robot's LeRobot recording with the converted release's features",
    "rollout": "lerobot-rollout of a dvrk policy on the dvrk robot (its merged state split for the policy)",
    "closed-loop": "every trial in closed loop on the simulated dVRK: policies beside closed-loop baselines",
}


def main(argv: list[str] | None = None) -> int:
    """Run one command; the exit status is 0 when it succeeded, 1 for a data error, 2 for a usage error."""
    flags, name, rest = _split(list(sys.argv[1:] if argv is None else argv))
    prog = "lerobot-dvrk"
    try:
        options = _top_parser().parse_args(flags)
        module = _command_module(name)
        prog = f"lerobot-dvrk {name}"
        args = _command_parser(name, module).parse_args(rest)
    except CliError as err:
        return _fail(prog, err)
    except SystemExit as done:  # --help, --version
        return int(done.code or 0)
    args.debug = args.debug or options.debug
    set_quiet(args.quiet or options.quiet)
    try:
        return int(module.run(args) or 0)
    except (Exception, KeyboardInterrupt) as err:
        return _fail(prog, err, with_traceback=args.debug)


def _split(argv: list[str]) -> tuple[list[str], str | None, list[str]]:
    """(global flags, command name, the command's arguments): the command is the first non-option word."""
    for i, word in enumerate(argv):
        if not word.startswith("-"):
            return argv[:i], word, argv[i + 1 :]
    return argv, None, []


def _command_module(name: str | None) -> ModuleType:
    choose = f"choose one of {', '.join(COMMANDS)} (see `lerobot-dvrk --help`)"
    if name is None:
        raise UsageError(f"no command given: {choose}")
    if name not in COMMANDS:
        raise UsageError(f"unknown command {name!r}: {choose}")
    return importlib.import_module(f"{__name__}.{name.replace('-', '_')}")


def _command_parser(name: str, module: ModuleType) -> CliParser:
    parser = CliParser(prog=f"lerobot-dvrk {name}", description=COMMANDS[name], parents=[_global_flags()])
    module.add_arguments(parser)
    return parser


def _top_parser() -> CliParser:
    commands = "\n".join(f"  {name:<12} {help_}" for name, help_ in COMMANDS.items())
    parser = CliParser(
        prog="lerobot-dvrk",
        usage="lerobot-dvrk [--debug] [--quiet] <command> [options]",
        description="The d-lfd dVRK needle-insertion dataset as a LeRobot dataset, policies and evaluation.",
        epilog=f"commands:\n{commands}\n\n`lerobot-dvrk <command> --help` lists a command's options.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        parents=[_global_flags()],
    )
    parser.add_argument("--version", action="version", version=f"lerobot-dvrk {__version__}")
    return parser


def _global_flags() -> argparse.ArgumentParser:
    """The flags every command takes, before or after its name."""
    flags = argparse.ArgumentParser(add_help=False)
    flags.add_argument(
        "--debug", action="store_true", help="on an error, print its traceback before the one-line message"
    )
    flags.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    return flags


def _fail(prog: str, err: BaseException, with_traceback: bool = False) -> int:
    close_bars()
    if with_traceback:
        traceback.print_exception(err)
    message, code = describe(err)
    print(f"{prog}: error: {message}", file=sys.stderr)
    return code
