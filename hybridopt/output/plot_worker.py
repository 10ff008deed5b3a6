"""Draw solution.png in a second process while the solve runs.

Importing matplotlib takes about half a second and drawing the figure about a third of one; a
solve of a small problem takes less. The ``hybridopt solve`` command therefore starts this
worker before it builds the NLP: the worker imports matplotlib on the second core while the
first builds and solves, receives the figure's data (:class:`~hybridopt.output.figure_data.
SolutionFigure`, pickled) as soon as the solution is unpacked, and draws while the first core
measures and verifies. It returns the PNG's bytes; the parent writes the file, inside its
output journal, as it writes every other file. The worker never touches the output directory
and never imports CasADi.

Anything that goes wrong in the worker (it cannot start, dies, draws nothing, takes too long)
makes :meth:`PlotWorker.result` return None, and the caller draws in its own process as
before: the worker changes when solution.png is drawn, never whether or how.
``HYBRIDOPT_PLOT_WORKER=0`` turns it off; so does a machine with one core, where it could only
compete with the solve.

Protocol (binary, on the worker's stdin and stdout): the parent sends an 8-byte big-endian
length and the pickled figure, then closes stdin; the worker answers ``OK`` + length + PNG, or
``ER`` + length + a UTF-8 message.
"""

from __future__ import annotations

import os
import pickle
import struct
import subprocess
import sys
import threading
from pathlib import Path
from typing import IO, Any

ENV_SWITCH = "HYBRIDOPT_PLOT_WORKER"
_LEN = struct.Struct(">Q")


def enabled() -> bool:
    """True when a worker may be started: not switched off, and a second core to run on."""
    if os.environ.get(ENV_SWITCH, "1").strip().lower() in ("0", "false", "no", "off"):
        return False
    return (os.cpu_count() or 1) > 1


def plot_asked(path: str | Path, sets: list[str] | None = None) -> bool:
    """Return whether the problem file at ``path`` may ask for solution.png: False only when it
    says ``output: {plot: false}`` and no ``--set`` assignment touches ``output`` (a hint for
    starting the worker before the file is loaded: a worker started for a file that turns the
    plot off imports matplotlib on the second core for nothing, beside the solve)."""
    if any(str(s).strip().startswith("output") for s in sets or []):
        return True
    try:
        import yaml

        p = Path(path)
        if p.stat().st_size > 1 << 20:
            return True
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        data = yaml.load(p.read_text(encoding="utf-8"), Loader=loader)  # safe: no tags run
    except Exception:  # the loader proper reports what is wrong with the file
        return True
    output = data.get("output") if isinstance(data, dict) else None
    return not (isinstance(output, dict) and output.get("plot") is False)


class PlotWorker:
    """A child process that has matplotlib loaded and draws one solution figure."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self._proc = proc
        self._sender: threading.Thread | None = None
        self._answered = False

    @classmethod
    def start(cls) -> PlotWorker | None:
        """Start a worker (it begins importing matplotlib at once); None if none can be started."""
        if not enabled():
            return None
        # the child imports the hybridopt and matplotlib this process sees, from this process's
        # path; -S skips the site machinery (.pth files, the editable-install finder), a fifth
        # of the child's start, which that path makes unneeded
        root = str(Path(__file__).resolve().parents[2])
        path = [root] + [p for p in sys.path if p and os.path.isdir(p)]
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(dict.fromkeys(path))}
        try:
            proc = subprocess.Popen([sys.executable, "-S", "-m", "hybridopt.output.plot_worker"],
                                    stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                    stderr=subprocess.DEVNULL, env=env)
        except OSError:
            return None
        return cls(proc)

    def submit(self, figure: Any) -> None:
        """Send the figure to draw. The pipe is written from a thread: the child reads it only
        once its imports are done, and the solve must not wait for that."""
        if self._sender is not None:
            raise RuntimeError("a plot worker draws one figure")
        data = pickle.dumps(figure, protocol=pickle.HIGHEST_PROTOCOL)
        self._sender = threading.Thread(target=self._send, args=(data,), daemon=True)
        self._sender.start()

    def _send(self, data: bytes) -> None:
        try:
            assert self._proc.stdin is not None
            self._proc.stdin.write(_LEN.pack(len(data)) + data)
            self._proc.stdin.close()
        except (OSError, ValueError):  # the worker has gone: result() says None
            pass

    def result(self, timeout: float = 120.0) -> bytes | None:
        """Return the PNG's bytes, or None if the worker did not draw it (the caller draws)."""
        if self._sender is None:
            return None
        out: list[bytes | None] = [None]

        def read() -> None:
            try:
                assert self._proc.stdout is not None
                out[0] = _read_reply(self._proc.stdout)
            except (OSError, ValueError, struct.error):
                out[0] = None

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        reader.join(timeout)
        if reader.is_alive():
            self.close()
            return None
        self._answered = True
        self.close()
        return out[0]

    def close(self) -> None:
        """End the worker: it exits by itself once it has answered; otherwise it is killed."""
        proc = self._proc
        try:
            proc.wait(2.0 if self._answered else 0.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        for f in (proc.stdin, proc.stdout):
            try:
                if f is not None:
                    f.close()
            except (OSError, ValueError):
                pass


def _read_exact(stream: IO[bytes], n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = stream.read(n - len(data))
        if not chunk:
            raise ValueError("the plot worker closed its pipe early")
        data += chunk
    return data


def _read_reply(stream: IO[bytes]) -> bytes | None:
    """Read the worker's answer: the PNG's bytes, or None for an error message."""
    tag = _read_exact(stream, 2)
    (n,) = _LEN.unpack(_read_exact(stream, _LEN.size))
    body = _read_exact(stream, n)
    return body if tag == b"OK" else None


def serve(stdin: IO[bytes], stdout: IO[bytes]) -> int:
    """The worker's side: load matplotlib, read one figure, answer with its PNG (or the error)."""
    from hybridopt.output.figure import draw_solution  # matplotlib: the import to overlap

    head = stdin.read(_LEN.size)
    if len(head) < _LEN.size:  # the parent needed no figure after all
        return 0
    (n,) = _LEN.unpack(head)
    try:
        png = draw_solution(pickle.loads(_read_exact(stdin, n)))
        stdout.write(b"OK" + _LEN.pack(len(png)) + png)
    except Exception as exc:  # noqa: BLE001 - any failure goes back as a message; the parent draws
        msg = f"{type(exc).__name__}: {exc}".encode("utf-8", "replace")
        stdout.write(b"ER" + _LEN.pack(len(msg)) + msg)
    stdout.flush()
    return 0


if __name__ == "__main__":
    code = serve(sys.stdin.buffer, sys.stdout.buffer)
    # the answer is out: skip the interpreter's teardown of matplotlib, the parent may be waiting
    os._exit(code)
