"""The operator verbs over a running graph: `rig topic`, `rig node`, `rig param`, `rig diag`."""
