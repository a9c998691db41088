"""`--scheduling KEY=VALUE` as `rig sim` and `rig bench` take it (aofc_rig.cli.main._scheduling)."""
import pytest

from aofc_rig.cli import main as cli
from aofc_rig.cli.arguments import parser


def _options(*settings: str):
    return cli._scheduling(parser().parse_args(["sim", "--mode", "realtime", "--processes", "--scheduling", *settings]))


@pytest.mark.parametrize("given, cpus", [("cpus=0", "0"), ("cpus=1", "1"), ("cpus=0,1", "0,1"), ("cpus=0-1", "0-1")])
def test_a_cpu_list_yaml_reads_as_a_number_is_taken_as_the_text_given(given, cpus):
    assert _options(given).cpus == cpus


def test_numbers_and_booleans_keep_their_types():
    options = _options("blas_threads=2", "lock_memory=true")
    assert (options.blas_threads, options.lock_memory) == (2, True)
