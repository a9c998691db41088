"""Watching and tuning the rig live in Foxglove: a WebSocket bridge node (foxglove.sdk.v1) and a layout."""
