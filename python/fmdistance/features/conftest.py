"""pytest: skip the transformer's doctests where scikit-learn is not installed (it is optional)."""

import importlib.util

collect_ignore = [] if importlib.util.find_spec("sklearn") else ["_transformer.py"]
