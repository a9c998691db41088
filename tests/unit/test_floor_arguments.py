"""The platform's floor (aofc_rig.bench.floor): its arguments (its processes: tests/system/test_floor.py)."""

import pytest

from aofc_rig.bench import floor


def test_a_bad_role_is_refused_in_one_line(capsys):
    with pytest.raises(SystemExit) as exit_info:
        floor.main(["plant", "ring"])
    assert exit_info.value.code == 2 and "invalid choice: 'plant'" in capsys.readouterr().err
