"""Opening a recording in the Rerun viewer bundled with rerun-sdk (``uavrelay view``).

Two ways (rerun-sdk 0.46's ``rerun`` binary, package ``rerun_cli``):

- native: ``rerun FILE.rrd --port P``, the desktop viewer (needs a display); ``P`` is the port of
  the viewer's own gRPC server (rerun's default 9876).
- web: ``rerun FILE.rrd --serve-web --bind 127.0.0.1 --web-viewer-port W --port G``. The binary
  loads the file into a gRPC message proxy on ``127.0.0.1:G`` (it buffers the messages for
  late-arriving viewers) and serves the web viewer's page and Wasm on ``127.0.0.1:W``. The page
  alone shows an empty viewer: it loads a recording only from the ``url`` query parameter, so the
  address to open is ``http://127.0.0.1:W/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3AG%2Fproxy``
  (:func:`web_viewer_url`). Both ports listen on the loopback interface only (rerun's own default
  is 0.0.0.0); ``--serve-web`` rather than ``--web-viewer``, which would open a browser itself.

``uavrelay view --port N`` picks both web ports: the page on N, the proxy on N + 1 (defaults 9090
and 9876). :func:`view` checks the ports are free before it starts the viewer, waits until both
answer, prints the URL, opens it in a browser where one exists (:func:`open_browser`), and on
SIGINT or SIGTERM stops the viewer it started (SIGTERM, then SIGKILL after 5 s) before it returns,
so no process keeps the ports. On Linux the viewer also gets SIGTERM from the kernel if uavrelay
itself dies (``PR_SET_PDEATHSIG``).
"""

from __future__ import annotations

import functools
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.parse
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, TextIO

from .recording import RecordingError, resolve_recording
from planner.errors import RunFailure
from planner.parallel import die_with_parent

__all__ = [
    "DEFAULT_WEB_PORT",
    "DEFAULT_GRPC_PORT",
    "ViewerFailure",
    "ViewerPorts",
    "viewer_ports",
    "web_viewer_url",
    "rerun_executable",
    "viewer_command",
    "start_viewer",
    "stop_viewer",
    "open_browser",
    "view",
]

#: rerun's default ports: the web viewer's page and its gRPC message proxy.
DEFAULT_WEB_PORT = 9090
DEFAULT_GRPC_PORT = 9876
#: How long the viewer may take to listen on its ports [s], and to exit after SIGTERM [s].
START_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 5.0
LOOPBACK = "127.0.0.1"


class ViewerFailure(RunFailure):
    """The viewer did not start or serve (the input was fine); the message says what happened."""


@dataclass(frozen=True)
class ViewerPorts:
    """TCP ports on 127.0.0.1: ``web`` serves the web viewer's page (web mode only), ``grpc`` the
    gRPC message proxy that holds the recording (web) or the native viewer's own server."""

    web: int
    grpc: int


def viewer_ports(port: int | None, *, web: bool) -> ViewerPorts:
    """The ports for ``uavrelay view --port N``: web mode the page on N and the proxy on N + 1,
    native mode the viewer's server on N; ``None``: rerun's defaults (9090, 9876).

    Raises :class:`RecordingError` (bad input) for a port outside 1..65535 (65534 in web mode).
    """
    if port is None:
        return ViewerPorts(DEFAULT_WEB_PORT, DEFAULT_GRPC_PORT)
    top = 65534 if web else 65535
    if not isinstance(port, int) or isinstance(port, bool) or not 1 <= port <= top:
        raise RecordingError(f"--port: {port!r} is not a TCP port in 1..{top}" + (" (the web viewer also uses N + 1)" if web else ""))
    return ViewerPorts(port, port + 1) if web else ViewerPorts(DEFAULT_WEB_PORT, port)


def web_viewer_url(ports: ViewerPorts) -> str:
    """The address that opens the recording in the web viewer: the page with ``?url=`` the
    proxy's ``rerun+http://127.0.0.1:G/proxy`` (percent-encoded, as rerun prints it)."""
    proxy = f"rerun+http://{LOOPBACK}:{ports.grpc}/proxy"
    return f"http://{LOOPBACK}:{ports.web}/?url={urllib.parse.quote(proxy, safe='')}"


def rerun_executable() -> Path:
    """The ``rerun`` viewer binary shipped with rerun-sdk (package ``rerun_cli``)."""
    try:
        import rerun_cli
    except ImportError:
        raise RecordingError("the Rerun viewer is not installed (package rerun_cli of rerun-sdk); pip install rerun-sdk") from None
    exe = Path(rerun_cli.__file__).parent / ("rerun.exe" if sys.platform.startswith("win") else "rerun")
    if not exe.is_file():
        raise RecordingError(f"the Rerun viewer binary is missing: expected {exe}")
    return exe


def viewer_command(rrd: str | Path, *, web: bool = False, ports: ViewerPorts = ViewerPorts(DEFAULT_WEB_PORT, DEFAULT_GRPC_PORT)) -> list[str]:
    """The command line that opens ``rrd`` (a .rrd file): the native viewer with its server on
    ``ports.grpc``, or (``web``) the web viewer's page on ``127.0.0.1:ports.web`` and the proxy
    on ``127.0.0.1:ports.grpc``, never on other interfaces (module docstring)."""
    cmd = [str(rerun_executable()), str(rrd), "--port", str(int(ports.grpc))]
    if web:
        cmd += ["--serve-web", "--bind", LOOPBACK, "--web-viewer-port", str(int(ports.web))]
    return cmd


def _port_in_use(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # a TIME_WAIT left by a client is no listener
        try:
            s.bind((LOOPBACK, port))
        except OSError:
            return True
    return False


def _answers(port: int) -> bool:
    try:
        with socket.create_connection((LOOPBACK, port), timeout=0.5):
            return True
    except OSError:
        return False


def start_viewer(target: str | Path, *, web: bool = False, port: int | None = None, **popen_kw: Any) -> tuple[subprocess.Popen, ViewerPorts]:
    """Start the viewer on ``target`` (run directory, .rrd; :func:`recording.resolve_recording`)
    without waiting; returns the process and its ports (:func:`viewer_ports`).

    Checks first that the ports are free on 127.0.0.1 (else :class:`RecordingError` naming the
    port and ``--port``); the native viewer needs a display (on Linux ``DISPLAY`` or
    ``WAYLAND_DISPLAY``; else :class:`RecordingError` suggesting ``--web``). The viewer runs in its
    own session, so a terminal's Ctrl-C reaches uavrelay, which stops it (:func:`stop_viewer`).
    """
    rrd = resolve_recording(target)
    ports = viewer_ports(port, web=web)
    if not web and sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise RecordingError("no display for the native Rerun viewer (DISPLAY and WAYLAND_DISPLAY are unset); "
                             "use --web to serve the web viewer on 127.0.0.1")
    for p in (ports.web, ports.grpc) if web else (ports.grpc,):
        if _port_in_use(p):
            raise RecordingError(f"--port: 127.0.0.1:{p} is in use by another program; choose another with --port N")
    kw: dict[str, Any] = {"start_new_session": True, **popen_kw}
    if sys.platform.startswith("linux"):  # the kernel sends the viewer SIGTERM when uavrelay dies, however it ends
        kw.setdefault("preexec_fn", functools.partial(die_with_parent, os.getpid(), sig=signal.SIGTERM, parent_handles_signals=False))
    return subprocess.Popen(viewer_command(rrd, web=web, ports=ports), **kw), ports


def stop_viewer(proc: subprocess.Popen, timeout_s: float = STOP_TIMEOUT_S) -> int:
    """SIGTERM the viewer, SIGKILL it if it is still running after ``timeout_s`` [s]; returns its status."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=timeout_s)
    return proc.returncode


def wait_until_serving(proc: subprocess.Popen, ports: ViewerPorts, timeout_s: float = START_TIMEOUT_S) -> None:
    """Return once both web ports accept connections; :class:`ViewerFailure` if the viewer exits
    first or does not listen within ``timeout_s`` [s]."""
    deadline = time.monotonic() + timeout_s
    while not (_answers(ports.web) and _answers(ports.grpc)):
        if proc.poll() is not None:
            raise ViewerFailure(f"the Rerun web viewer exited with status {proc.returncode} before it served on "
                                f"127.0.0.1:{ports.web} and :{ports.grpc}")
        if time.monotonic() > deadline:
            raise ViewerFailure(f"the Rerun web viewer did not listen on 127.0.0.1:{ports.web} and :{ports.grpc} within {timeout_s:g} s")
        time.sleep(0.1)


def open_browser(url: str) -> bool:
    """Open ``url`` in a graphical browser if there is one; never fails. False (nothing opened)
    on Linux without ``DISPLAY``/``WAYLAND_DISPLAY`` (a text-mode browser would take over the
    terminal the viewer reports to), when :mod:`webbrowser` finds no browser, or when it fails."""
    import webbrowser

    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return False
    try:
        return bool(webbrowser.get().open(url, new=2))
    except Exception:  # webbrowser.Error, or a browser that cannot start: the printed URL still works
        return False


class _Stop(Exception):
    """Raised in the main thread by the SIGTERM handler of :func:`view`."""


def view(target: str | Path, *, web: bool = False, port: int | None = None, out: TextIO | None = None,
         browser: Callable[[str], bool] = open_browser) -> int:
    """Open a recording (see :func:`start_viewer`) and wait until the viewer exits or uavrelay
    gets SIGINT or SIGTERM, which stop the viewer (:func:`stop_viewer`) before returning 0.

    Web mode waits until both ports serve, then prints the viewer's address
    (:func:`web_viewer_url`) on ``out`` (default stdout) and passes it to ``browser``. Returns the
    viewer's exit status when it ends by itself, 0 when stopped by a signal.
    """
    def on_term(signum: int, frame: Any) -> None:
        raise _Stop(signum)

    previous = signal.signal(signal.SIGTERM, on_term)
    proc = None
    try:
        proc, ports = start_viewer(target, web=web, port=port)
        if web:
            wait_until_serving(proc, ports)
            url = web_viewer_url(ports)
            stream = out or sys.stdout
            print(f"Rerun web viewer: {url}", file=stream, flush=True)
            print(f"(page on 127.0.0.1:{ports.web}, recording served on 127.0.0.1:{ports.grpc}; Ctrl-C stops it)",
                  file=sys.stderr, flush=True)
            browser(url)
        return proc.wait()
    except (KeyboardInterrupt, _Stop):
        return 0
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second SIGTERM does not cut the clean-up short
        if proc is not None:
            stop_viewer(proc)
        signal.signal(signal.SIGTERM, previous)
