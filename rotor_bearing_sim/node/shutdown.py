"""
Start rclpy so that SIGINT and SIGTERM both raise KeyboardInterrupt in the main thread.

rclpy's own handlers (Jazzy, SignalHandlerOptions.ALL) shut the context down from the signal
handler, so a timer callback that is publishing at that moment fails with "publisher's
context is invalid" and the process ends with a traceback. Here the signal only raises
KeyboardInterrupt between Python bytecodes (a GIL-free kernel call returns first); main()
then destroys the node and shuts rclpy down in order, and the exit code is 0.
"""

import signal

import rclpy
from rclpy.signals import SignalHandlerOptions


def _interrupt(signum, frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


def init_interruptible(args=None) -> None:
    """Call rclpy.init without rclpy's signal handlers; SIGINT, SIGTERM interrupt instead."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
