"""The reruns of one record (hold loads, target jumps) refuse what they cannot rerun."""

import json

import pytest

from studies.hold_loads import main


def test_an_unknown_key_and_a_bad_period_are_refused(tmp_path, capsys):
    (tmp_path / "trials.jsonl").write_text(json.dumps({"key": "tube/haptic/trial=0"}) + "\n")
    out = tmp_path / "loads.csv"
    with pytest.raises(SystemExit) as refused:
        main(["--records", str(tmp_path), "--key", "tube/haptic/trial=1", "--out", str(out)])
    assert refused.value.code == 2
    assert "no record with key 'tube/haptic/trial=1'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--records", str(tmp_path), "--key", "k", "--out", str(out), "--every", "0"])
    with pytest.raises(SystemExit):
        main(["--records", str(tmp_path / "absent"), "--key", "k", "--out", str(out)])
    assert not out.exists()


def test_the_target_jump_count_refuses_an_unknown_key_and_a_bad_jump(tmp_path, capsys):
    from studies.target_jumps import main as jumps

    (tmp_path / "trials.jsonl").write_text(json.dumps({"key": "tube/haptic/trial=0"}) + "\n")
    with pytest.raises(SystemExit) as refused:
        jumps(["--records", str(tmp_path), "--key", "other"])
    assert refused.value.code == 2
    assert "no record with key 'other'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        jumps(["--records", str(tmp_path), "--key", "tube/haptic/trial=0", "--jump", "-1"])
