"""The viewer tier's view of the apps (aofc_rig.viewer_apps, which `make live-figures` drives
too), and its one wait on a Plot panel's legend."""
from aofc_rig.viewer_apps import *  # noqa: F403 (the tier's names: viewers.Site, viewers.VIEWERS, ...)
from aofc_rig.viewer_apps import WAIT_S, App, Viewer
from support import wait_for


def wait_for_values(app: App, viewer: Viewer, panel: str, labels: list[str]) -> dict[str, float]:
    """A number in the legend of ``panel`` for every series of ``labels``."""
    return wait_for(lambda: app.legend_numbers(panel, labels),
                    lambda: f"{viewer.label} {panel}: a value for each of {labels}; "
                            f"the legend shows {app.legend_values(panel, labels)}", WAIT_S)
