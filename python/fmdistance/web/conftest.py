"""pytest: skip the doctests of the modules that need the web extra where it is not installed."""

import importlib.util

_WEB = all(importlib.util.find_spec(m) for m in ("fastapi", "uvicorn"))
collect_ignore = [] if _WEB else ["_app.py", "_routes.py", "_models.py"]
