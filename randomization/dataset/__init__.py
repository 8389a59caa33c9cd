"""Datasets on disk in the LeRobot v3 layout, written in atomic shards with manifests."""
