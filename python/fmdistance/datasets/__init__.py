"""Data sets: generated motions for demos and tests (``synthetic``)."""
