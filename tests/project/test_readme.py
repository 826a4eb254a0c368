"""The README's generated blocks (python -m smc_gym.readme): built from leaderboard.md and bench.md, and
current in this checkout."""
import shutil

import pytest

from smc_gym import readme

from conftest import ROOT


LEADERBOARD = """# smc-gym leaderboard

## case1

| rank | controller | mean RMSE [deg] | RMSE j1 [deg] |
| ---: | --- | ---: | ---: |
| 1 | b | 0.5000 | 0.4 |
| 2 | ag | 1.6773 [1.4928, 1.8157] (3 seeds) | 1.7 ± 0.4 |

## light-arm

| rank | controller | mean RMSE [deg] | RMSE j1 [deg] |
| ---: | --- | ---: | ---: |
| 1 | ag | 0.9000 [0.8, 1.0] (3 seeds) | 1.0 ± 0.1 |
| 2 | b | 2.0000 | 2.0 |

## Tuned at equal effort

| rank | controller | mean RMSE [deg] |
| ---: | --- | ---: |
| 1 | b | 9.0 |
"""


def test_the_table_has_a_row_per_policy_in_case1_order_and_a_column_per_scenario():
    lines = readme.leaderboard_table(LEADERBOARD).splitlines()
    assert lines[0] == "| controller | case1 | light-arm |"
    assert lines[2:] == ["| b | 0.5000 (1) | 2.0000 (2) |", "| ag | 1.6773 (2) | 0.9000 (1) |"]


def test_a_leaderboard_without_case1_is_refused():
    with pytest.raises(ValueError, match="case1"):
        readme.leaderboard_table(LEADERBOARD.replace("## case1", "## other"))


def test_this_checkouts_readme_is_current():
    old, new = readme.update(ROOT)
    assert old == new, "README.md is out of date: run python -m smc_gym.readme"


def test_check_fails_on_a_stale_block_and_the_update_fixes_it(tmp_path):
    (tmp_path / "leaderboard").mkdir()
    (tmp_path / "leaderboard" / "robustness").mkdir()
    for name in ("leaderboard.md", "bench.md", "paper_check.md", "robustness/robustness.md"):
        shutil.copy(ROOT / "leaderboard" / name, tmp_path / "leaderboard" / name)
    text = (ROOT / "README.md").read_text()
    (tmp_path / "README.md").write_text(text.replace("| proposed-tuned | ", "| proposed-tuned | 9", 1))
    assert readme.main(["--root", str(tmp_path), "--check"]) == 1
    assert readme.main(["--root", str(tmp_path)]) == 0
    assert readme.main(["--root", str(tmp_path), "--check"]) == 0
    assert (tmp_path / "README.md").read_text() == text
    (tmp_path / "README.md").write_text("no markers")
    assert readme.main(["--root", str(tmp_path), "--check"]) == 2


HELDOUT = """# smc-gym leaderboard

## Held-out test split

Every policy on the protocol's held-out episodes.

| rank | policy | test: mean RMSE, whole episode (ranking) [deg] | gap test / train |
| ---: | --- | ---: | ---: |
| 1 | pid | 2.1020 | 1.23 |
| 2 | ag | 2.6298 | 1.18 |

The train-distribution and validation RMSE per window:

| policy | train: mean RMSE first 1 s [deg] |
| --- | ---: |
| pid | 2.0853 |

## case1
"""


def test_the_heldout_block_is_the_test_split_ranking_table():
    assert readme.heldout_block(HELDOUT).splitlines() == HELDOUT.split("\n\n")[3].splitlines()
    assert readme.heldout_block(HELDOUT.replace("## Held-out test split", "## Held out")).startswith("(No held-out split ran")
    with pytest.raises(ValueError, match="no ranking table"):
        readme.heldout_block(HELDOUT.replace("| rank | policy", "| policy | rank"))


TRACKS_MD = """## Effort tracks

Each track ...

### Track tight: limit 150 N m

Budgets per run and joint: ...

#### tight / test (the held-out test split: every policy at this limit)

| rank | controller | mean RMSE |
| ---: | --- | ---: |
| 1 | pid | 1.5000 |
| over | ag | 0.9000 |

over: over the track's budget on test ...

#### tight / case2

| rank | controller | mean RMSE |
| ---: | --- | ---: |
| 1 | pid | 3.0000 |

### Track wide: limit 1000 N m

#### wide / case2

| rank | controller | mean RMSE |
| ---: | --- | ---: |
| 1 | pid | 2.0000 |

## RL agents: training budgets

What each agent's figures were bought with.

| agent | algorithm | budget [control periods] |
| --- | --- | ---: |
| ag | sac | 819,200 |

## The leaderboard per arm
"""


def test_the_track_test_block_is_each_tracks_test_split_table():
    block = readme.track_test_block(TRACKS_MD)
    assert block.startswith("Track tight, every policy at 150 N m on the test split:\n\n| rank | controller |")
    assert "| over | ag | 0.9000 |" in block and "3.0000" not in block and "wide" not in block  # wide ran no test split
    assert readme.track_test_block(TRACKS_MD.replace("#### tight / test", "#### tight / other")).startswith("(No effort")
    with pytest.raises(ValueError, match="no ranking table"):
        readme.track_test_block(TRACKS_MD.replace("| rank | controller | mean RMSE |\n| ---: | --- | ---: |\n| 1 | pid | 1.5",
                                                  "text\n| 1 | pid | 1.5", 1))


def test_the_agents_block_is_the_training_budgets_table():
    table = "| agent | algorithm | budget [control periods] |\n| --- | --- | ---: |\n| ag | sac | 819,200 |"
    assert readme.agents_block(TRACKS_MD) == table
    assert readme.agents_block(TRACKS_MD.replace("## RL agents: training budgets", "## RL")).startswith("(No RL agent ran")
    with pytest.raises(ValueError, match="has no table"):
        readme.agents_block(TRACKS_MD.replace("| agent |", "| name |"))


def test_the_agents_test_block_is_the_verdict_table_and_its_sentence():
    verdict = ("| agent | evaluated under | test: mean RMSE [deg] |\n| --- | --- | ---: |\n| ag | track tight | 0.9000 |")
    sentence = "Measured on the test split: no test episode ended by a limit for ag (1 of 1)."
    md = TRACKS_MD.replace("| ag | sac | 819,200 |\n",
                           f"| ag | sac | 819,200 |\n\nOn the test split:\n\n{verdict}\n\n{sentence}\n")
    assert readme.agents_test_block(md) == f"{verdict}\n\n{sentence}"
    assert readme.agents_test_block(md.replace(sentence, "Other text.")) == verdict  # the sentence only when generated
    assert readme.agents_block(md).startswith("| agent | algorithm |")  # the budgets table stays the agents block
    assert readme.agents_test_block(TRACKS_MD).startswith("(No RL agent ran on the test split")  # no verdict table
