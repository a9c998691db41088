"""Watching and tuning the rig live in Foxglove: a WebSocket bridge node (foxglove.sdk.v1 and
foxglove.websocket.v1 on one port) and a layout."""
