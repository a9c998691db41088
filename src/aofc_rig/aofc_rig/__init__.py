"""Composition of the emulated rig: scenarios, headless loop, metrics, the rig command."""
