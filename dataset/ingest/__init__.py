"""Ingest: solver exports (Faceshift CSV, Live Link Face, matrix pairs) and their audio into session folders and the `import` stage."""
