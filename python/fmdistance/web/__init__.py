"""``fmdistance serve``: a local web app to explore a library (needs the ``web`` extra).

Pages: **Library** (every entry, sortable and filterable, failed files with their error), **Map**
(3-D map of a feature set, coloured by label or a metadata column, outliers marked; a click opens
the take), **Take** (the skeleton played back in 3-D, the energy against time under it with the
spikes marked, the nearest takes played side by side in sync), **Search** (drop a BVH or AMC file,
or pick an entry), **Outliers** and the **Report**. Everything is served from this machine:
plotly.js comes from the installed plotly package, the player is plain canvas code shipped here.

The JSON API lives under ``/api/`` and is described by ``/api/openapi.json`` (the API page lists
it). The web layer holds no math: joint positions come from :mod:`fmdistance.kinematics`,
neighbours from :class:`fmdistance.MotionSearch`, maps and outliers from :mod:`fmdistance.analysis`.

Security: the server binds 127.0.0.1 unless told otherwise; files are read only through library
entry ids (hashes), never through a path a client sends; uploads are capped, read with the usual
readers in a private temporary folder and never added to the library; pages render every name
and label as text.

>>> from fmdistance import web
>>> web.DEFAULT_HOST, web.DEFAULT_PORT
('127.0.0.1', 8765)
"""

from __future__ import annotations

import os
import threading

from ..errors import FMDistanceError

__all__ = ["create_app", "serve", "DEFAULT_HOST", "DEFAULT_PORT"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765


def _need_extra(e: ImportError):
    return FMDistanceError(
        f"fmdistance serve needs the web extra ({e.name or e} is missing): pip install 'fmdistance[web]'"
    )


def create_app(library: str | os.PathLike, **kwargs):
    """The FastAPI app of one library (keyword arguments: see :func:`fmdistance.web._app.create_app`)."""
    try:
        from ._app import create_app as _create  # lazy: loads fastapi, pandas, pyarrow
    except ImportError as e:
        raise _need_extra(e) from None
    return _create(library, **kwargs)


def serve(
    library: str | os.PathLike,
    *,
    host: str = DEFAULT_HOST,
    port: int = DEFAULT_PORT,
    open_browser: bool = False,
    report_dir: str | os.PathLike | None = None,
    max_upload_bytes: int | None = None,
    log_level: str = "warning",
    ready=None,
    allow_hosts=(),
    labels: str | os.PathLike | None = None,
) -> None:
    """Runs the app with uvicorn until interrupted.

    Parameters
    ----------
    library : path-like
        The library file.
    host, port : str, int
        Where to listen (port 0: any free port).
    open_browser : bool
        Open the Library page in the default browser once listening.
    report_dir : path-like, optional
        A report folder to serve (``fmdistance report -o DIR``).
    max_upload_bytes : int, optional
        Largest upload (default 64 MiB).
    log_level : str
        uvicorn's log level.
    ready : callable, optional
        Called with the URL once the server listens.
    allow_hosts : iterable of str
        More ``Host`` names to answer to, beyond this machine's own and ``host`` (every other is
        refused: DNS rebinding).
    labels : path-like, optional
        The labels CSV of the Label page (accepted labels are saved into it).
    """
    try:
        import uvicorn  # lazy: optional (fmdistance[web])

        from ._app import DEFAULT_MAX_UPLOAD, allowed_hosts  # lazy: loads fastapi, pandas, pyarrow
    except ImportError as e:
        raise _need_extra(e) from None
    import socket  # lazy: 3 more modules at import

    app = create_app(library, report_dir=report_dir, max_upload_bytes=max_upload_bytes or DEFAULT_MAX_UPLOAD,
                     hosts=allowed_hosts(host, allow_hosts), labels=labels)  # fmt: skip
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, port))
        sock.listen(128)
    except OSError as e:
        sock.close()
        raise FMDistanceError(f"cannot listen on {host}:{port}: {e.strerror or e}") from None
    bound = sock.getsockname()[1]
    shown = f"[{host}]" if ":" in host else host
    url = f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else shown}:{bound}/library"
    config = uvicorn.Config(app, log_level=log_level, access_log=False)
    server = uvicorn.Server(config)


    def announce():
        while not server.started:
            if server.should_exit:
                return
            threading.Event().wait(0.05)
        if ready is not None:
            ready(url)
        if open_browser:
            import webbrowser  # lazy: 2 more modules at import

            webbrowser.open(url)

    threading.Thread(target=announce, daemon=True, name="fmdistance-serve-ready").start()
    try:
        server.run(sockets=[sock])
    finally:
        sock.close()
