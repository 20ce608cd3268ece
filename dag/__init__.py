"""a2f pipeline runner: DVC-style stages declared in pipelines.yaml, tracked in pipelines.lock."""

__version__ = "0.1.0"
