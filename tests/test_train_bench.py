"""python -m train.bench: figures for each config, nothing written, bad input refused first."""

from __future__ import annotations

import re
import tempfile

import pytest

from train import bench

# sac.yaml with a short warm-up and small batches: a run of seconds
TINY_SAC = ("base: sac.yaml\nalgorithm:\n  learning_starts: 64\n  batch_size: 32\n"
            "  policy_kwargs: {net_arch: [16, 16]}\n")
LONG = "tiny_with_two_gradient_steps.yaml"  # longer than the table's 24-character column


def test_each_config_gets_a_rate_and_its_ratio_to_the_first(tmp_path, monkeypatch, capsys):
    temp = tmp_path / "temp"  # the temp dir, where SB3's default logger makes a folder
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temp))
    (tmp_path / "tiny.yaml").write_text(TINY_SAC)
    (tmp_path / LONG).write_text(TINY_SAC.replace("learning_starts: 64",
                                                            "learning_starts: 64\n  "
                                                            "gradient_steps: 2"))
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    rates = bench.main(["--configs", f"tiny.yaml,{LONG}", "--steps", "40"])
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written
    assert not [p for p in temp.iterdir() if p.name.startswith("SB3-")]  # nor an empty log
    assert len(rates) == 2 and all(rate > 0 for rate in rates)
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:3] == ["config", "env", "steps/s"]
    first, second = (line.split() for line in lines[1:])
    assert first[0] == "tiny.yaml" and float(first[2]) == 1.0
    assert second[0] == LONG
    # a name longer than the column keeps the rates under their heading
    rate_ends = {line.index(line.split()[1]) + len(line.split()[1]) for line in lines[1:]}
    assert rate_ends == {lines[0].index("steps/s") + len("steps/s")}
    assert float(second[2]) == pytest.approx(rates[1] / rates[0], abs=0.006)
    # the wall time of the budget at that rate: sac.yaml's 600,000 steps
    assert second[3:] == [f"{600_000 / rates[1] / 60:.0f}", "min", "for", "600,000", "steps"]


@pytest.mark.parametrize("argv, message", [
    (["--steps", "0"], "--steps must be in [1, 1000000], got 0"),
    (["--steps", "2000000"], "--steps must be in [1, 1000000], got 2000000"),
    (["--seed", "-1"], "--seed must be in [0, 4294967295], got -1"),
    (["--configs", "sac.yaml,"], "--configs must be comma-separated config names"),
    (["--configs", "nowhere.yaml"], "nowhere.yaml"),
])
def test_bad_input_is_refused_before_any_training(argv, message, monkeypatch, refused):
    monkeypatch.setattr(bench, "throughput", lambda *args: pytest.fail("trained"))
    err = refused(bench.main, argv)
    assert err.startswith("python -m train.bench: error: ") and message in err
    assert re.search(r"Traceback", err) is None
