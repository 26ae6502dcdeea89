"""The hold-load rerun refuses what it cannot rerun, in one line."""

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
