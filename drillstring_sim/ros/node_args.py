"""Command-line arguments of a node executable before ``--ros-args`` (no ROS import)."""

from __future__ import annotations

import sys
from typing import Callable


def check_user_args(exe: str, argv: list[str], help_text: Callable[[], str]) -> int | None:
    """Handle ``--help`` and reject stray arguments before ``--ros-args``.

    Returns the exit status to stop with (0 after printing help, 2 for an
    unexpected argument, with one line on stderr), or ``None`` to go on.
    """
    user_args = argv[1:]
    if "--ros-args" in user_args:
        user_args = user_args[:user_args.index("--ros-args")]
    if any(a in ("-h", "--help") for a in user_args):
        try:
            print(help_text(), flush=True)
        except BrokenPipeError:  # `plant_node --help | head`: the reader left, not an error
            import os

            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    if user_args:
        print(f"{exe}: error: unexpected argument {user_args[0]!r} (ROS arguments go after --ros-args; "
              f"see --help)", file=sys.stderr)
        return 2
    return None


def parse_tool_args(parse: Callable[[list[str]], object], prog: str, argv: list[str] | None):
    """``(argv, args)`` of a tool with an argparse interface (recorder, player, rerun_bridge).

    ``parse`` (e.g. ``parser.parse_args``) gets the arguments around ``--ros-args``; the ROS arguments
    stay in ``argv`` for ``rclpy.init``.  A malformed ``--ros-args`` part: one error line, exit status 2.
    ``-h``/``--help`` before ``--ros-args`` is answered by ``parse`` before rclpy is imported (instant).
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    before_ros = argv[:argv.index("--ros-args")] if "--ros-args" in argv else argv
    if "-h" in before_ros or "--help" in before_ros:
        parse(before_ros)  # argparse prints the help and exits
    from rclpy.utilities import remove_ros_args

    try:
        own = remove_ros_args([prog, *argv])[1:]
    except Exception as exc:  # noqa: BLE001 - rcl's argument parser: a bad --ros-args part, one line
        print(f"{prog}: error: {str(exc).splitlines()[0] if str(exc) else exc!r}", file=sys.stderr)
        raise SystemExit(2) from None
    return argv, parse(own)
