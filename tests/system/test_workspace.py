"""The colcon workspace, as `ros2 run` on a full install uses it, and the parameter files as
`rig config` writes them (the packages as files: tests/unit/test_workspace_files.py)."""
import json
import os
import shutil
import sys
from pathlib import Path

from aofc_rig import configs
from support import REPO, run_process


def test_colcon_build_installs_a_runnable_executable(tmp_path):
    """Build a copy of ros_ws (which takes its packages from ../src) and run `rig` from
    install/aofc_rig/lib/aofc_rig/, with the environment of install/setup.bash."""
    shutil.copytree(REPO / "src", tmp_path / "src", ignore=shutil.ignore_patterns("*.egg-info", "__pycache__"))
    shutil.copytree(REPO / "ros_ws", tmp_path / "ros_ws", symlinks=True,
                    ignore=shutil.ignore_patterns("build", "install", "log"))
    ws = tmp_path / "ros_ws"
    colcon = Path(sys.executable).with_name("colcon")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("COLCON", "AMENT", "PYTHONPATH"))}
    build = run_process([str(colcon), "build", "--event-handlers", "console_cohesion-"], 300, cwd=ws, env=env)
    assert build.returncode == 0, build.stdout + build.stderr
    exe = ws / "install" / "aofc_rig" / "lib" / "aofc_rig" / "rig"
    assert exe.is_file() and os.access(exe, os.X_OK)
    script = (f"source {ws / 'install' / 'setup.bash'} && "
              f"{sys.executable} -c 'import aofc_rig, pendulum_sim; "
              "print(aofc_rig.__file__, pendulum_sim.__file__)' && "
              f"{exe} sim --headless --scenario proposed --duration 0.5 --json")
    run = run_process(["bash", "-c", script], 120, cwd=ws, env=env)
    assert run.returncode == 0, run.stderr
    where, report = run.stdout.strip().splitlines()
    assert all(path.startswith(str(ws / "install")) for path in where.split()), where
    assert json.loads(report)["finite"] is True
    # a node executable where `ros2 run pendulum_sim pendulum_node` finds it, and its config
    node = ws / "install" / "pendulum_sim" / "lib" / "pendulum_sim" / "pendulum_node"
    assert (ws / "install" / "pendulum_sim" / "share" / "pendulum_sim" / "config" / "pendulum.yaml").is_file()
    bad = run_process(["bash", "-c", f"source {ws / 'install' / 'setup.bash'} && {node} --ros-args -p J1:=-1.0"],
                      60, cwd=ws, env=env)
    assert bad.returncode == 2 and "J1" in bad.stderr, bad.stderr


def test_parameter_files_are_what_rig_config_writes(rig_exe):
    """The config/*.yaml files are generated from the parameter declarations (`rig config`)."""
    assert configs.stale(configs.source_root()) == []
    check = run_process([rig_exe, "config", "--check"], 120)
    assert check.returncode == 0, check.stderr
