"""Pseudo-terminals that stand for serial devices in tests: a real pty pair whose slave end is
reached through a stable path (a symlink, as udev's ``/dev/serial/by-id/...``), unplugged by
closing the master end and plugged back as a new pair behind the same path."""

from __future__ import annotations

import contextlib
import os
import termios
import tty
from pathlib import Path

__all__ = ["Pty"]


class Pty:
    """A serial device on a pseudo-terminal.

    Args:
        path: where the device appears (a symlink to the slave end, ``/dev/pts/N``).
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.master: int | None = None
        self._slave: int | None = None
        self.plug()

    def plug(self) -> None:
        """A new pty pair behind :attr:`path` (the device is there)."""
        master, slave = os.openpty()
        # raw: the line discipline must not turn \n into \r\n or eat bytes of binary frames
        tty.setraw(slave, termios.TCSANOW)
        self.master = master
        target = os.ttyname(slave)
        # this process keeps the slave open until a reader has it, so that bytes written before
        # the driver opens it are not lost with the last close of the slave
        self._slave = slave
        tmp = self.path.with_name(self.path.name + ".new")
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        tmp.symlink_to(target)
        tmp.replace(self.path)

    def unplug(self) -> None:
        """Close both ends and remove the path: a reader gets EIO, then finds nothing."""
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()
        for fd in (self.master, self._slave):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self.master = None
        self._slave = None

    def write(self, data: bytes) -> None:
        """Bytes from the device to its reader."""
        assert self.master is not None, "unplugged"
        view = memoryview(data)
        while view:
            n = os.write(self.master, view)
            view = view[n:]

    def close(self) -> None:
        self.unplug()
