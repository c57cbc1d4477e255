"""Perception: images, masks, disparity and camera poses → observed graphs and routes.

Imports ``graphs`` and ``schemas``; never FastAPI or the database.
"""
