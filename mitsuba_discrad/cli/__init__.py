from .app import main  # noqa: F401
