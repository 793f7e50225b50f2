"""
Start rclpy so that SIGINT and SIGTERM both raise KeyboardInterrupt; end the process fast.

rclpy's own handlers (Jazzy, SignalHandlerOptions.ALL) shut the context down from the signal
handler, so a timer callback that is publishing at that moment fails with "publisher's
context is invalid" and the process ends with a traceback. Here the signal only raises
KeyboardInterrupt between Python bytecodes (a GIL-free kernel call returns first); main()
then destroys the node and shuts rclpy down in order, and the exit code is 0.
"""

import os
import signal
import sys

import rclpy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import get_default_context


def _interrupt(signum, frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


def init_interruptible(args=None) -> None:
    """Call rclpy.init without rclpy's signal handlers; SIGINT, SIGTERM interrupt instead."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)


def end_process(code: int) -> None:
    """
    End the process with `code` once the node is destroyed and rclpy shut down.

    The default context is destroyed first, so DDS says goodbye and the node leaves the
    graph at once; then the process exits without the interpreter's finalization, which
    takes 0.3 to 0.5 s here (numba's LLVM and rclpy's extension teardown) and over a second
    on a loaded machine, against the one second the node has to end after a signal.
    Everything the node writes (a recording, the log) is closed before this is called.
    """
    get_default_context().destroy()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
