"""Work done in a forked copy of this process, on the second core, while this process goes on.

A fresh ``hybridopt solve`` of a small problem spends a good part of its time in work that only
needs what the process holds already and could be done beside the solve: the measurements of
the solution build their CasADi Functions the first time they run, and the coarse-grid start of
a fine NLP solves a small NLP that the fine solver's build does not need. A forked copy shares
the problem, the model and the transcription as they are (copy-on-write), does that work and
sends back its pickled answer; same code on the same numbers, so the answer is the one this
process would have computed, bit for bit.

The copy changes when the work is done, never what it is: if it cannot be forked, dies, or
answers with an error, :meth:`ForkedCopy.result` returns None and the caller does the work
itself. It is used where fork is safe and useful: Linux (fork without exec is not safe with
macOS's system libraries; Windows has no fork), two cores or more, ``HYBRIDOPT_FORK`` not 0.
The copy closes every inherited file descriptor but its two pipes (and, when asked, its standard
output), and ends with ``os._exit``: no atexit handler, lock release or buffer of this process
runs twice.

Protocol, on two pipes: the copy runs its warm-up and sends ``R``; if it takes an input, the
parent sends an 8-byte big-endian length and the pickled input; the copy answers ``OK`` + length
+ the pickled answer, or ``ER`` + length + a message.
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

ENV_SWITCH = "HYBRIDOPT_FORK"
_LEN = struct.Struct(">Q")


def enabled() -> bool:
    """True when work may be forked off: Linux, two cores, not switched off."""
    if os.environ.get(ENV_SWITCH, "1").strip().lower() in ("0", "false", "no", "off"):
        return False
    return sys.platform.startswith("linux") and hasattr(os, "fork") and (os.cpu_count() or 1) > 1


def idle_core() -> bool:
    """True when a core is free for a copy: work a copy does on speculation (the start point's
    measurements) only pays on a core nothing else wants; on a busy machine it takes time from
    the solve instead.

    Read from the tasks of other processes runnable *now* (the kernel's count in
    ``/proc/loadavg`` less this process's own running threads: numpy's BLAS threads spin for a
    while after a call): fewer than the other cores. Where that is not there, from the last
    minute's load average, with half a core of margin (it counts this process's own
    predecessors too: solves run one after another keep it near 1 with the second core idle,
    and it lags a burst by a minute; on this project's 2-core VM the benchmark's load wandered
    across 1.5, and each process that gave up its copy there took 0.11 s, a quarter of it,
    longer)."""
    cores = os.cpu_count() or 1
    others = others_runnable()
    if others is not None:
        return others < cores - 1
    try:
        load = os.getloadavg()[0]
    except OSError:
        return False
    return load < cores - 0.5


#: the kernel's load file (its fourth field is "runnable/all" scheduling entities) and this
#: process's threads
LOADAVG = "/proc/loadavg"
TASKS = "/proc/self/task"


def others_runnable() -> int | None:
    """Return the tasks (threads) of other processes runnable now, or None where the system
    does not say."""
    try:
        with open(LOADAVG, "rb") as f:
            runnable = int(f.read().split()[3].split(b"/")[0])
        own = 0
        for task in os.listdir(TASKS):
            with open(f"{TASKS}/{task}/stat", "rb") as f:
                stat = f.read()
            state = stat.rindex(b")") + 2  # after the command's name, which may hold ")"
            own += stat[state:state + 1] == b"R"
    except (OSError, ValueError, IndexError):
        return None
    return max(0, runnable - own)


class ForkedCopy:
    """A forked copy of this process that computes one answer."""

    def __init__(self, pid: int, to_child: int, from_child: int, takes_input: bool) -> None:
        self._pid, self._to, self._from = pid, to_child, from_child
        self._ready = False
        self._asked = not takes_input  # an input sent, or none needed

    @classmethod
    def start(cls, answer: Callable[[Any], Any], warm_up: Callable[[], None] | None = None, *,
              takes_input: bool = True, output: bool = False) -> ForkedCopy | None:
        """Fork; the copy runs ``warm_up()`` (errors ignored: it only prepares), says it is ready,
        then answers ``answer(x)`` for the input ``x`` sent with :meth:`submit` (``takes_input``)
        or ``answer(None)`` at once. ``output``: the copy keeps this process's standard output
        and error (a solve's log), else it writes nothing. None if no copy is made (not
        :func:`enabled`; with a ``warm_up``, also when no core is :func:`idle_core`)."""
        if not enabled() or (warm_up is not None and not idle_core()):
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
            _child(down_r, up_w, warm_up, answer, takes_input, output)
        os.close(down_r)
        os.close(up_w)
        return cls(pid, down_w, up_r, takes_input)

    def ready(self, timeout: float | None = 0.0) -> bool:
        """True once the copy has finished its warm-up (waits up to ``timeout``; None: until then)."""
        if not self._ready and self._pid:
            readable, _, _ = select.select([self._from], [], [], timeout)
            if readable:
                self._ready = os.read(self._from, 1) == b"R"
                if not self._ready:  # an end of file: the copy is gone
                    self.close()
        return self._ready

    def submit(self, value: Any) -> bool:
        """Send the input to a ready copy; False (and the copy ended) if it is not ready yet,
        when doing the work here is quicker than waiting for it."""
        if not self.ready():
            self.close()
            return False
        try:
            data = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
            # the copy reads at once (it is ready and waiting), so a long write never stalls
            _write_all(self._to, _packed(data))
        except (OSError, pickle.PicklingError):
            self.close()
            return False
        self._asked = True
        return True

    def result(self, timeout: float | None = None) -> Any | None:
        """Return the copy's answer, waiting up to ``timeout`` seconds (None: as long as it runs),
        or None (the caller does the work itself); the copy is ended either way."""
        if not self._asked or not self._pid:
            self.close()
            return None
        try:
            if not self.ready(timeout):
                return None
            head = _read_exactly(self._from, 2 + _LEN.size, timeout)
            if head is None:
                return None
            body = _read_exactly(self._from, _LEN.unpack(head[2:])[0], timeout)
            if body is None or head[:2] != b"OK":
                return None
            return pickle.loads(body)
        except Exception:  # noqa: BLE001 - anything unreadable: the caller does the work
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


def _child(read_fd: int, write_fd: int, warm_up: Callable[[], None] | None,
           answer: Callable[[Any], Any], takes_input: bool, output: bool) -> None:
    """The copy's whole life: warm up, say ready, answer what is sent (or at once), exit."""
    code = 0
    try:
        _detach(keep=(read_fd, write_fd), output=output)
        # this process's sys.stdout may write to a descriptor just closed (a test's capture) or
        # to no descriptor (a notebook's stream): the copy's write to 1 and 2, the inherited
        # terminal with ``output``, else /dev/null
        sys.stdout = open(1, "w", buffering=1, closefd=False)  # noqa: SIM115 - until os._exit
        sys.stderr = open(2, "w", buffering=1, closefd=False)  # noqa: SIM115
        try:
            if warm_up is not None:
                warm_up()
        except Exception:  # noqa: BLE001 - a warm-up only prepares; its results are thrown away
            pass
        _write_all(write_fd, b"R")
        value = None
        if takes_input:
            head = _read_exactly(read_fd, _LEN.size, None)
            if head is None:  # the parent did the work itself, or ended
                os._exit(0)
            value = pickle.loads(_read_exactly(read_fd, _LEN.unpack(head)[0], None) or b"")
        try:
            reply = b"OK" + _packed(pickle.dumps(answer(value), protocol=pickle.HIGHEST_PROTOCOL))
        except Exception as exc:  # noqa: BLE001 - reported, and the parent does the work
            reply = b"ER" + _packed(f"{type(exc).__name__}: {exc}".encode())
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except OSError:  # a closed terminal must not lose the answer
            pass
        _write_all(write_fd, reply)
    except BaseException:  # noqa: BLE001 - a copy must never unwind into the parent's code
        code = 1
    os._exit(code)


def _detach(keep: tuple[int, ...], output: bool) -> None:
    """Close every inherited descriptor but ``keep`` (the plot worker's pipes, the output
    directory's lock), and point 0 (and 1 and 2 unless ``output``) at /dev/null."""
    null = os.open(os.devnull, os.O_RDWR)
    for fd in (0,) if output else (0, 1, 2):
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
