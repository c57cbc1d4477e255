"""Pure graph algorithms of Loom: topology, uniqueness, matching, route networks.

Nothing here imports OpenCV, open3d, onnxruntime, FastAPI or does I/O.
"""
