"""The installed version of Loom."""

from importlib.metadata import PackageNotFoundError, version

try:
    VERSION = version("loom")
except PackageNotFoundError:  # running from a source tree that was not installed
    VERSION = "0.0.0+source"
