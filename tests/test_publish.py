"""python -m eval.reports.publish: the README's headline table and the model cards are what the
shipped cache gives, the README stays short, and a stale or unmarked file is named."""

from __future__ import annotations

import warnings

import pytest

from agents.catalogue import learned_configurations, shipped_agents
from eval.commandline import UsageError
from eval.reports import publish
from eval.stats import wilson_interval

README_LIMIT_BYTES = 10 * 1024


@pytest.fixture(scope="module")
def generated() -> dict:
    """Every file the command writes, with its text (computed once: about 20 s)."""
    return publish.outputs(publish.Published())


def test_the_readme_and_every_card_are_as_generated(generated):
    stale = [str(path) for path, text in generated.items() if path.read_text() != text]
    assert stale == [], f"run python -m eval.reports.publish: {stale}"
    for c in learned_configurations().values():
        card = generated[c.folder / publish.CARD_NAME]
        assert card.startswith("---\nlibrary_name: stable-baselines3\n")
        assert f'pretrained("{c.name}")' in card and "## Training" in card
        assert ("**The answer to:**" in card) == c.is_shipped


def test_the_readme_is_short_and_names_every_shipped_agent():
    text = publish.README.read_text()
    assert len(text.encode()) <= README_LIMIT_BYTES
    for name, c in shipped_agents().items():  # in the which-agent table, after its aliases
        assert f"`{name}` |" in text
        for alias in c.aliases:
            assert f"| `{alias}` or " in text


def test_check_names_a_stale_file_and_writes_nothing(tmp_path, monkeypatch, capsys, generated):
    readme, card = tmp_path / "README.md", tmp_path / "card.md"
    text = generated[publish.README]
    stale = text.replace("| `pid` |", "| `pid` | 100.0 |", 1)
    readme.write_text(stale)
    card.write_text("fresh")
    monkeypatch.setattr(publish, "Published", lambda: None)
    monkeypatch.setattr(publish, "outputs", lambda published: {readme: text, card: "fresh"})
    assert publish.main(["--check"]) == 1
    err = capsys.readouterr().err
    assert "README.md" in err and "card.md" not in err
    assert readme.read_text() == stale
    assert publish.main([]) == 0 and readme.read_text() == text  # written without --check
    assert publish.main(["--check"]) == 0


def test_a_readme_without_its_markers_is_refused():
    with pytest.raises(UsageError, match="marker lines once each"):
        publish.readme_with_table("# no table here\n", "TABLE")
    text = f"a\n{publish.BEGIN}\nold\n{publish.END}\nb\n"
    assert publish.readme_with_table(text, "NEW") == "a\nNEW\nb\n"
    with pytest.raises(UsageError):
        publish.readme_with_table(text + publish.END, "NEW")


def test_figures_of_an_entry_by_hand():
    entry = {"per_episode": {"success": [1, 1, 0, 1], "mission_success": [0, 1, 0, 0],
                             "miss_distance_m": [10.0, 30.0, 500.0, None],
                             "total_propellant_kg": [2.0, 4.0, 6.0, None]}}
    f = publish.figures_of(entry)
    assert f["success"].value == 0.75
    assert (f["success"].low, f["success"].high) == wilson_interval(3, 4)
    assert f["mission"].value == 0.25
    assert f["miss"].value == 30.0  # the median of the three flown
    assert f["propellant"].value == pytest.approx(4.0)
    assert f["miss"].low <= 30.0 <= f["miss"].high
    assert publish.Cell(None).text() == "—"
    assert publish.Cell(0.5, 0.4, 0.6).text(100.0) == "50.0 [40.0, 60.0]"


def test_the_readme_quick_start_runs(capsys):
    """The README's first Python block, as a newcomer pastes it (from the checkout's root)."""
    text = publish.README.read_text()
    block = text.split("```python\n", 1)[1].split("```", 1)[0]
    with warnings.catch_warnings():  # the agent's own warnings (a state not passed back) fail
        warnings.simplefilter("error", UserWarning)
        exec(compile(block, "README.md", "exec"), {})  # noqa: S102 (the project's own README)
    success, miss = capsys.readouterr().out.split()
    assert success in ("True", "False") and float(miss) >= 0.0


def test_every_catalogue_setting_has_a_home_suite_for_its_model_cards():
    from agents.catalogue import SETTINGS
    from eval.reports.publish import HOME_SUITE
    from eval.suites import SUITE_NAMES as FROZEN

    assert set(HOME_SUITE) == set(SETTINGS)
    assert set(HOME_SUITE.values()) <= set(FROZEN)
    assert HOME_SUITE["flight-v2"] == "flight-heldout-v2"
