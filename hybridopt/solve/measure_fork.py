"""Measure the solution (local errors, their estimate, the verification) in a forked copy of this process.

The measurements of a solve build CasADi Functions the first time they run in a process (the
mode integrators and guards of the replay, the local re-integration of every interval); in a
fresh ``hybridopt solve`` of a small problem that is about a tenth of the process's time, spent
after Ipopt returns. So once the NLP is transcribed, the solve forks: the copy shares the
problem, the model and the transcription as they are, and measures the start point while this
process builds the solver and Ipopt runs; that builds those Functions on the second core. When
Ipopt returns, its outcome goes to the copy, which makes the solution from it with the same code
and measures it as the inline path would (:func:`hybridopt.solve.pipeline.measure`), while this
process unpacks, summarizes and diagnoses the same solution. Same code on the same numbers: the
copy's answer is the inline answer, bit for bit.

The copy changes when the measurements are made, never what they are: if it cannot be forked,
is not ready when the solution is (its measurement of the start point still running), dies, or
answers with an error, :meth:`MeasureFork.result` returns None and the caller measures inline.
It is used where fork is safe and useful: Linux (fork without exec is not safe with macOS's
system libraries; Windows has no fork), two cores or more, ``HYBRIDOPT_MEASURE_FORK`` not 0.
The copy closes every inherited file descriptor but its two pipes, writes nothing but its
answer, and ends with ``os._exit`` (no atexit handler, lock release or buffered output of this
process runs twice).

Protocol, on two pipes: the copy sends ``R`` once its measurement of the start point is done;
the parent sends an 8-byte big-endian length and the pickled outcome; the copy answers ``OK`` +
length + the pickled :class:`~hybridopt.solve.pipeline.Measured`, or ``ER`` + length + a message.
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import struct
import sys
from collections.abc import Callable
from typing import Any

ENV_SWITCH = "HYBRIDOPT_MEASURE_FORK"
_LEN = struct.Struct(">Q")
#: how long the parent waits for the copy's answer once the copy has the outcome (its work is
#: the inline work; a copy that takes longer is stuck, and the inline path is taken)
ANSWER_TIMEOUT = 300.0


def enabled() -> bool:
    """True when the measurements may run in a forked copy: Linux, two cores, not switched off."""
    if os.environ.get(ENV_SWITCH, "1").strip().lower() in ("0", "false", "no", "off"):
        return False
    return sys.platform.startswith("linux") and hasattr(os, "fork") and (os.cpu_count() or 1) > 1


class MeasureFork:
    """A forked copy of this process that measures one solution."""

    def __init__(self, pid: int, to_child: int, from_child: int) -> None:
        self._pid, self._to, self._from = pid, to_child, from_child
        self._ready = False
        self._submitted = False

    @classmethod
    def start(cls, warm_up: Callable[[], None], measure: Callable[[Any], Any]) -> MeasureFork | None:
        """Fork; the copy runs ``warm_up()`` (errors ignored: it only builds Functions), says it is
        ready, then answers ``measure(outcome)`` for the outcome sent. None if no copy is made."""
        if not enabled():
            return None
        down_r, down_w = os.pipe()
        up_r, up_w = os.pipe()
        sys.stdout.flush()
        sys.stderr.flush()
        try:
            pid = os.fork()
        except OSError:
            for fd in (down_r, down_w, up_r, up_w):
                os.close(fd)
            return None
        if pid == 0:  # the copy: never returns
            _child(down_r, up_w, warm_up, measure)
        os.close(down_r)
        os.close(up_w)
        return cls(pid, down_w, up_r)

    def ready(self) -> bool:
        """True once the copy has finished its measurement of the start point (never blocks)."""
        if not self._ready and self._pid:
            readable, _, _ = select.select([self._from], [], [], 0)
            if readable:
                self._ready = os.read(self._from, 1) == b"R"
                if not self._ready:  # an end of file: the copy is gone
                    self.close()
        return self._ready

    def submit(self, outcome: Any) -> bool:
        """Send the solve's outcome to a ready copy; False (and the copy ended) if it is not
        ready, when measuring inline is quicker than waiting for it."""
        if not self.ready():
            self.close()
            return False
        try:
            data = pickle.dumps(outcome, protocol=pickle.HIGHEST_PROTOCOL)
            # the copy reads at once (it is ready and waiting), so a long write never stalls
            _write_all(self._to, _LEN.pack(len(data)) + data)
            os.close(self._to)
            self._to = -1
        except (OSError, pickle.PicklingError):
            self.close()
            return False
        self._submitted = True
        return True

    def result(self, timeout: float = ANSWER_TIMEOUT) -> Any | None:
        """Return the copy's measurements, or None (the caller measures inline)."""
        if not self._submitted or not self._pid:
            self.close()
            return None
        try:
            head = _read_exactly(self._from, 2 + _LEN.size, timeout)
            if head is None:
                return None
            body = _read_exactly(self._from, _LEN.unpack(head[2:])[0], timeout)
            if body is None or head[:2] != b"OK":
                return None
            return pickle.loads(body)
        except Exception:  # noqa: BLE001 - anything unreadable: measure inline
            return None
        finally:
            self.close()

    def close(self) -> None:
        """End the copy (if it still runs) and reap it; idempotent."""
        for fd in (self._to, self._from):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._to = self._from = -1
        if self._pid:
            try:
                os.kill(self._pid, signal.SIGKILL)
            except OSError:
                pass
            try:
                os.waitpid(self._pid, 0)
            except OSError:
                pass
            self._pid = 0


def _child(read_fd: int, write_fd: int, warm_up: Callable[[], None], measure: Callable[[Any], Any]) -> None:
    """The copy's whole life: warm up, say ready, measure what is sent, answer, exit."""
    code = 0
    try:
        _detach(keep=(read_fd, write_fd))
        try:
            warm_up()
        except Exception:  # noqa: BLE001 - the start point's measurements are thrown away
            pass
        _write_all(write_fd, b"R")
        head = _read_exactly(read_fd, _LEN.size, None)
        if head is None:  # the parent measured inline or ended
            os._exit(0)
        outcome = pickle.loads(_read_exactly(read_fd, _LEN.unpack(head)[0], None) or b"")
        try:
            answer = b"OK" + _packed(pickle.dumps(measure(outcome), protocol=pickle.HIGHEST_PROTOCOL))
        except Exception as exc:  # noqa: BLE001 - reported, and the parent measures inline
            answer = b"ER" + _packed(f"{type(exc).__name__}: {exc}".encode())
        _write_all(write_fd, answer)
    except BaseException:  # noqa: BLE001 - a copy must never unwind into the parent's code
        code = 1
    os._exit(code)


def _detach(keep: tuple[int, ...]) -> None:
    """Close every inherited descriptor but ``keep`` (the plot worker's pipes, the output
    directory's lock), and point 0, 1 and 2 at /dev/null: the copy writes only its answer."""
    null = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1, 2):
        os.dup2(null, fd)
    try:
        fds = [int(name) for name in os.listdir("/proc/self/fd")]
    except OSError:
        fds = list(range(3, 256))
    for fd in fds:
        if fd > 2 and fd not in keep:
            try:
                os.close(fd)
            except OSError:
                pass


def _packed(data: bytes) -> bytes:
    return _LEN.pack(len(data)) + data


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def _read_exactly(fd: int, n: int, timeout: float | None) -> bytes | None:
    """Return ``n`` bytes from ``fd``; None at an end of file or when ``timeout`` passes."""
    chunks, got = [], 0
    while got < n:
        if timeout is not None:
            readable, _, _ = select.select([fd], [], [], timeout)
            if not readable:
                return None
        chunk = os.read(fd, min(n - got, 1 << 20))
        if not chunk:
            return None
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)
