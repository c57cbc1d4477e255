"""``loom eval instances|stereo|scene``: the pipelines on public and synthetic data."""
