"""Who can reach the graph that `rig` starts or talks to: --network's meaning, set in the
environment the node processes inherit."""
from __future__ import annotations

import argparse
import os
import sys


def reach(args: argparse.Namespace) -> None:
    """Keep the graph on this host unless --network; say so, with the domain, on stderr. The
    node processes the graph starts inherit the environment."""
    from rig_common import dds

    if args.network:
        dds.open_to_network()
    else:
        os.environ[dds.RANGE_ENV] = "LOCALHOST"
    domain = os.environ.get("ROS_DOMAIN_ID", "0")
    where = "reachable from other machines" if args.network else "this host only (--network to open it)"
    print(f"rig: ROS 2 domain {domain}, discovery {os.environ.get(dds.RANGE_ENV, 'SUBNET')}: "
          f"{where}", file=sys.stderr)
