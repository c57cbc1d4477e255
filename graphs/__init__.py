"""Pure graph algorithms of Loom: topology, uniqueness, matching, route networks.

Nothing here imports OpenCV, open3d, onnxruntime or FastAPI, and nothing does I/O but
the importers reading the XSD files of a folder the caller names (``xsd_dir``).
"""
