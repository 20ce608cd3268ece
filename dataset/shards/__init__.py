"""Shards: the `shard` stage (Parquet by subset and split, with a manifest), the splits, the loaders and the remote store."""
