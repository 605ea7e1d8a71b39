"""Running the node as a program: ``tcg-bt ros`` and ``python -m tcg_bt.programs.ros``.

Bad input never ends in a traceback: the parameters files are read first
(`tcg_bt.ros.parameters.check_params_files`), then rclpy starts, then the node
checks its parameters, model, tree and goals file; each problem is one line on
stderr naming the file or field, and exit status 2. Once it runs, a callback that raises
is one warning line and the node spins on (`_spin_once`). SIGINT and SIGTERM stop the
running session (outcome ``stopped``, the robot told to stop), let the last
messages go out and exit 0. This module imports rclpy only when it runs.
"""
from __future__ import annotations

import signal
import sys
import time
from typing import Sequence

from ..errors import InputError, TCGError
from ..ros.parameters import build_parser, check_params_files, overrides_of, split_argv


def _error(text: str) -> int:
    print(f"tcg-bt ros: error: {text}", file=sys.stderr)
    return 2


def _spin_once(executor, node) -> None:
    """One turn of the executor. A callback that raises (rclpy's own included: a request or
    message the node's guards did not foresee) is logged as one error line, and the node
    spins on: no request ends the process."""
    try:
        executor.spin_once(timeout_sec=0.05)
    except Exception as exc:      # noqa: BLE001 - the node outlives any one callback
        where = exc.__traceback__
        while where is not None and where.tb_next is not None:
            where = where.tb_next
        at = (f" at {where.tb_frame.f_code.co_filename.rsplit('/', 1)[-1]}:{where.tb_lineno}"
              if where is not None else "")
        node.warnings.warn("callback", f"a callback raised {type(exc).__name__}{at}: "
                                       f"{str(exc)[:200]} (ignored; the node runs on)")


def run(overrides: dict, ros_args: Sequence[str] = (), lifecycle: bool = False) -> int:
    """Spin the node until SIGINT/SIGTERM (or the last session with exit_when_done, or a
    lifecycle shutdown): the exit status."""
    try:
        check_params_files(ros_args)
    except InputError as exc:
        return _error(str(exc))
    try:
        import rclpy
        from ..ros.lifecycle_node import TCGLifecycleNode
        from ..ros.node import TCGNode
    except ImportError as exc:
        return _error(f"needs rclpy ({exc}): pip install 'tcg-bt[ros]'")
    from rclpy.exceptions import NameValidationException, ParameterException
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    stop: list[int] = []

    def on_signal(signum, _frame) -> None:
        stop.append(signum)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            rclpy.init(args=["tcg-bt-ros", *ros_args],
                       signal_handler_options=SignalHandlerOptions.NO)
        except Exception as exc:      # noqa: BLE001 - rcl's argument errors, as one line
            return _error(f"bad ROS arguments {' '.join(ros_args)!r}: "
                          f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}")
        node = executor = None
        try:
            try:
                node = (TCGLifecycleNode if lifecycle else TCGNode)("tcg", overrides)
            except (TCGError, ValueError, ParameterException) as exc:
                return _error(str(exc))
            except NameValidationException as exc:    # a name rclpy refuses (say, a server's)
                return _error(" ".join(str(exc).split(":")[0:2]).strip())
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            while not stop and not node.book.finished and rclpy.ok():
                _spin_once(executor, node)
            if stop:
                name = signal.Signals(stop[0]).name
                node.get_logger().info(f"{name}: shutting down; {node.summary()}")
                node.close(f"shutdown ({name})")
            else:
                node.close()
            # let the last messages (a stop command, a goal's cancel, the outcome) go out
            linger = time.monotonic() + (0.1 if stop else 0.3)
            while time.monotonic() < linger and rclpy.ok():
                executor.spin_once(timeout_sec=0.01)
            return 0
        finally:
            if executor is not None:    # before the context goes: else its __del__ at exit
                executor.shutdown(timeout_sec=1.0)      # raises (InvalidHandle) on stderr
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def main(argv: Sequence[str] | None = None) -> int:
    own, ros_args = split_argv(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(own)
    return run(overrides_of(args), ros_args, lifecycle=args.lifecycle)


if __name__ == "__main__":
    sys.exit(main())
