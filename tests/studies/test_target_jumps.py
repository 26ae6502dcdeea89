"""The target-jump count refuses what it cannot rerun, in one line."""

import json

import pytest

from studies.target_jumps import main


def test_the_target_jump_count_refuses_an_unknown_key_and_a_bad_jump(tmp_path, capsys):
    (tmp_path / "trials.jsonl").write_text(json.dumps({"key": "tube/haptic/trial=0"}) + "\n")
    with pytest.raises(SystemExit) as refused:
        main(["--records", str(tmp_path), "--key", "other"])
    assert refused.value.code == 2
    assert "no record with key 'other'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--records", str(tmp_path), "--key", "tube/haptic/trial=0", "--jump", "-1"])
