"""The application: pages, static assets, the API, upload limits and error mapping."""

from __future__ import annotations

import contextlib
import ipaddress
import logging
import os
import socket
from importlib import resources
from pathlib import Path

from fastapi import FastAPI, HTTPException, Request
from fastapi.middleware.gzip import GZipMiddleware
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, RedirectResponse, Response
from fastapi.staticfiles import StaticFiles

from .._version import __version__
from ..errors import FMDistanceError
from ._label import router as label_router
from ._routes import router
from ._state import ID_PATTERN, LibraryState

__all__ = ["create_app", "allowed_hosts", "DEFAULT_MAX_UPLOAD", "STATIC"]

log = logging.getLogger("fmdistance.web")

#: Largest upload /api/search takes (bytes), unless ``max_upload_bytes`` says otherwise.
DEFAULT_MAX_UPLOAD = 64 * 1024 * 1024
STATIC = Path(str(resources.files("fmdistance.web") / "static"))
PAGES = {"library", "map", "search", "outliers", "label", "duplicates", "report", "api"}
_SECURITY_HEADERS = {
    # everything is served from here: no other origin may run scripts or be framed in
    "Content-Security-Policy": (
        "default-src 'self'; img-src 'self' data: blob:; style-src 'self' 'unsafe-inline'; "
        "script-src 'self' 'unsafe-eval'; frame-ancestors 'self'; base-uri 'none'; form-action 'self'"
    ),
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
}


#: The names this machine answers to from its own browser.
LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")
_WILDCARD = ("0.0.0.0", "", "::")
_SAFE_METHODS = ("GET", "HEAD", "OPTIONS")


def allowed_hosts(host: str | None = None, extra=()) -> frozenset[str]:
    """The ``Host`` names the app answers to: this machine's own, the address it listens on, ``extra``.

    A server listening on every address (``0.0.0.0``) also answers to IP addresses and this machine's
    names. Any other name (``evil.example.com`` pointed at this machine: DNS rebinding) is refused.
    """
    names = {*LOCAL_HOSTS, *(str(h).lower().strip("[]") for h in extra)}
    if host is not None and host not in _WILDCARD:
        names.add(host.lower().strip("[]"))
    if host in _WILDCARD:
        names.update({"*ip*", socket.gethostname().lower(), socket.getfqdn().lower()})
    return frozenset(names)


def _host_name(value: str) -> str:
    """The name of a ``Host`` header, without its port (``[::1]:8000`` -> ``::1``)."""
    value = value.strip().lower()
    if value.startswith("["):
        return value[1 : value.find("]")] if "]" in value else value
    return value.rsplit(":", 1)[0] if value.count(":") == 1 else value


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


class _Guard:
    """Refuses what a hostile web page could make the user's browser send (pure ASGI, before any route).

    * a ``Host`` the server was not started for (DNS rebinding): 421;
    * a state-changing request (POST, PUT, PATCH, DELETE) from another origin (``Origin`` not this
      server's, or ``Sec-Fetch-Site`` neither ``same-origin`` nor ``none``): 403;
    * a body on ``/api/report`` that is not JSON (a cross-origin form or ``text/plain`` needs no
      preflight; JSON does): 415.
    """

    def __init__(self, app, hosts: frozenset[str]) -> None:
        self.app = app
        self.hosts = hosts

    def _host_ok(self, name: str) -> bool:
        return name in self.hosts or ("*ip*" in self.hosts and _is_ip(name))

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers") or []}
        host = headers.get("host", "")
        if not self._host_ok(_host_name(host)):
            shown = sorted(h for h in self.hosts if h != "*ip*")
            msg = (f"this server answers only to {', '.join(shown)} (the request was for {host[:100]!r}); "
                   "start it with --allow-host NAME to be reached by another name")  # fmt: skip
            return await _refuse(421, msg)(scope, receive, send)
        if scope["method"] not in _SAFE_METHODS:
            origin = headers.get("origin")
            site = headers.get("sec-fetch-site")
            if site is not None and site not in ("same-origin", "none"):
                return await _refuse(403, f"a {site} request may not change or upload anything here")(
                    scope, receive, send
                )
            if origin is not None and origin.lower() not in (f"http://{host.lower()}", f"https://{host.lower()}"):
                return await _refuse(403, f"a request from {origin[:100]!r} may not change or upload anything here")(
                    scope, receive, send
                )
            if scope["path"] == "/api/report":
                kind = headers.get("content-type", "").split(";")[0].strip().lower()
                if kind not in ("", "application/json"):
                    return await _refuse(415, f"/api/report takes no body or JSON, not {kind[:60]!r}")(
                        scope, receive, send
                    )
        return await self.app(scope, receive, send)


def _refuse(status: int, detail: str) -> JSONResponse:
    return JSONResponse({"detail": detail}, status_code=status, headers={"Cache-Control": "no-store"})


class UploadTooLarge(Exception):
    """A request body over the server's upload limit."""


class _BodyLimit:
    """Caps request bodies (pure ASGI, so a body is never read whole before it is counted)."""

    def __init__(self, app, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = int(max_bytes)

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["method"] not in ("POST", "PUT", "PATCH"):
            return await self.app(scope, receive, send)
        declared = dict(scope.get("headers") or []).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.max_bytes:
            # read (and drop) a bounded part of the body so the client sees the answer, then refuse
            budget = 2 * self.max_bytes + (1 << 20)
            while budget > 0:
                msg = await receive()
                if msg["type"] != "http.request":
                    break
                budget -= len(msg.get("body", b""))
                if not msg.get("more_body", False):
                    break
            return await _too_large(self.max_bytes)(scope, receive, send)
        seen, over, replaced = 0, False, False

        async def counted():
            nonlocal seen, over
            msg = await receive()
            if msg["type"] == "http.request":
                seen += len(msg.get("body", b""))
                if seen > self.max_bytes:
                    over = True
                    raise UploadTooLarge()
            return msg

        async def answer(msg):
            # the framework may turn the error into its own answer (a 400 for an unreadable body): say 413
            nonlocal replaced
            if not over:
                return await send(msg)
            if not replaced and msg["type"] == "http.response.start":
                replaced = True
                await _too_large(self.max_bytes)(scope, receive, send)

        try:
            return await self.app(scope, counted, answer)
        except UploadTooLarge:
            if not replaced:
                await _too_large(self.max_bytes)(scope, receive, send)


def _too_large(limit: int) -> JSONResponse:
    return JSONResponse(
        {"detail": f"the upload is larger than this server takes ({limit / 2**20:g} MiB; see --max-upload-mb)"},
        status_code=413,
    )


def _no_store(path: str) -> bool:
    return path.startswith("/api/")


def create_app(
    library: str | os.PathLike,
    *,
    report_dir: str | os.PathLike | None = None,
    max_upload_bytes: int = DEFAULT_MAX_UPLOAD,
    hosts=None,
    upload_limits=None,
    labels: str | os.PathLike | None = None,
) -> FastAPI:
    """The web app of one library (see :mod:`fmdistance.web`).

    Parameters
    ----------
    library : path-like
        A library file made by ``fmdistance index``.
    report_dir : path-like, optional
        A folder written by ``fmdistance report`` to serve as the Report page; without it the
        page offers to build one.
    max_upload_bytes : int
        Largest request body (a file dropped on the Search page).
    hosts : iterable of str, optional
        The ``Host`` names answered (default: :func:`allowed_hosts`, this machine's own names); any
        other is refused (DNS rebinding).
    upload_limits : UploadLimits, optional
        What one uploaded file may cost (channels, frames, seconds, memory) and how many are read at
        once (default :class:`~fmdistance.web._uploads.UploadLimits`).
    labels : path-like, optional
        The labels CSV the Label page reads and saves accepted labels into (default: the library's
        own labels, read-only).

    Raises
    ------
    FMDistanceError
        When the library cannot be opened.
    """
    from ._uploads import UploadBusy, UploadLimits, UploadReader  # lazy: loads multiprocessing

    state = LibraryState(library, report_dir=report_dir)
    state.upload_reader = UploadReader(upload_limits or UploadLimits())

    @contextlib.asynccontextmanager
    async def lifespan(app):
        yield
        state.close()
        state.upload_reader.close()

    app = FastAPI(
        lifespan=lifespan,
        title="fmdistance",
        version=__version__,
        description=(
            "Explore an FMDistance motion library: entries, 3-D maps, playback, neighbours, search by file. "
            "Entries are named by id (12 hex digits from /api/takes); files are never named by path."
        ),
        openapi_url="/api/openapi.json",
        docs_url=None,  # Swagger UI and ReDoc load from a CDN: the API page renders the schema instead
        redoc_url=None,
    )
    app.state.fmd = state
    app.state.labels_csv = Path(labels) if labels is not None else None
    app.state.max_upload_bytes = int(max_upload_bytes)
    app.add_middleware(GZipMiddleware, minimum_size=2048, compresslevel=5)
    app.add_middleware(_BodyLimit, max_bytes=max_upload_bytes)
    app.add_middleware(_Guard, hosts=frozenset(hosts) if hosts is not None else allowed_hosts())  # outermost

    @app.middleware("http")
    async def headers(request: Request, call_next):
        response = await call_next(request)
        for k, v in _SECURITY_HEADERS.items():
            response.headers.setdefault(k, v)
        if _no_store(request.url.path):
            response.headers.setdefault("Cache-Control", "no-store")
        return response

    @app.exception_handler(FMDistanceError)
    async def fmd_error(request: Request, exc: FMDistanceError):
        return JSONResponse({"detail": str(exc)}, status_code=400)

    @app.exception_handler(UploadBusy)
    async def busy(request: Request, exc: UploadBusy):
        return JSONResponse({"detail": str(exc)}, status_code=503, headers={"Retry-After": "5"})

    @app.exception_handler(UploadTooLarge)
    async def too_large(request: Request, exc: UploadTooLarge):
        return _too_large(app.state.max_upload_bytes)

    @app.exception_handler(HTTPException)
    async def http_error(request: Request, exc: HTTPException):
        if request.url.path.startswith("/api/") or exc.status_code != 404:
            return JSONResponse({"detail": exc.detail}, status_code=exc.status_code, headers=exc.headers)
        return _page("notfound", status=404)

    app.include_router(router)
    app.include_router(label_router)  # the Label page's API

    # ---------------------------------------------------------------- pages and assets
    def _page(name: str, status: int = 200) -> Response:
        return FileResponse(STATIC / f"{name}.html", status_code=status, media_type="text/html; charset=utf-8")

    @app.get("/", include_in_schema=False)
    def home():
        return RedirectResponse("/library")

    @app.get("/take/{take_id}", include_in_schema=False)
    def take_page(take_id: str):
        snap = state.snapshot()
        if not ID_PATTERN.match(take_id) or take_id not in snap.row_of:
            return _page("notfound", status=404)
        return _page("take")

    @app.get("/favicon.ico", include_in_schema=False)
    def favicon():
        return FileResponse(STATIC / "favicon.svg", media_type="image/svg+xml")

    @app.get("/vendor/plotly.min.js", include_in_schema=False)
    def plotly_js():
        return FileResponse(_plotly_js(), media_type="text/javascript", headers={"Cache-Control": "max-age=86400"})

    @app.get("/report/files/{name}", include_in_schema=False)
    def report_file(name: str):
        from ..analysis import REPORT_FILES  # lazy: 23 more modules at import

        folder = state.report.folder
        if name not in REPORT_FILES or folder is None or not (folder / name).is_file():
            return _page("notfound", status=404)
        # the report's interactive map is one self-contained page with plotly.js inline
        csp = _SECURITY_HEADERS["Content-Security-Policy"].replace("script-src", "script-src 'unsafe-inline'")
        return FileResponse(folder / name, headers={"Content-Security-Policy": csp})

    for page in sorted(PAGES):
        app.add_api_route(f"/{page}", (lambda p: lambda: _page(p))(page), include_in_schema=False,
                          response_class=HTMLResponse)  # fmt: skip
    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    return app


def _plotly_js() -> Path:
    """plotly.js as the plotly wheel ships it (no CDN)."""
    import plotly  # lazy: loads plotly

    path = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
    if not path.is_file():  # pragma: no cover - depends on the plotly build
        raise HTTPException(500, "plotly.min.js is not in the installed plotly package")
    return path
