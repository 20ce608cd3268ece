"""Sync: the `align` stage and its pure clock math, curves on the 30 FPS grid and audio placed frame by frame."""
