"""The leave-rule table: the fixed turns under the paper's leave rule alone beside ours, by
hand-built rollouts with known lengths, its verdict, and its place in the workflow."""

from __future__ import annotations

import json

import pytest
from conftest import job_counts

from giwt.config import ConfigError, compose_cfg
from giwt.report.fusion_summary import VERDICTS, leave_verdict
from giwt.report.leave_rule import leave_rule_table


def write_rollouts(path, task, policy, scenes, observed=0):
    """JSON lines of episodes: ``scenes`` maps scene -> [(length, reached) per robot]; the
    episode's own ``path_length`` and ``reached`` are robot ``observed``'s."""
    lines = [
        json.dumps(
            {
                "task": task,
                "policy": policy,
                "scene": s,
                "observed": observed,
                "path_length": robots[observed][0],
                "reached": robots[observed][1],
                "moving_lengths": [length for length, _ in robots],
                "moving_reached": [reached for _, reached in robots],
            }
        )
        for s, robots in scenes.items()
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


OURS = {0: [(10.0, True), (12.0, True)], 1: [(20.0, True), (5.0, False)]}
PAPER = {0: [(9.0, True), (12.0, True)], 1: [(18.0, False), (7.0, True)]}


class TestTable:
    def test_values_by_hand(self, tmp_path):
        """SR 3/4 each; APL 42/3 and 28/3; two robots both bring home (10, 12 against 9,
        12), so the paper rule's reduction is (11 - 10.5) / 11."""
        ours = write_rollouts(tmp_path / "ours.jsonl", "II", "left", OURS)
        paper = write_rollouts(tmp_path / "paper.jsonl", "II", "left", PAPER)
        frame, tex = leave_rule_table([ours], [paper], profile="tiny", n_boot=200, seed=0)
        (row,) = frame.to_dict("records")
        assert (row["task"], row["policy"], row["maps"], row["robots"]) == ("II", "left", 2, 4)
        assert row["sr_distbug"] == pytest.approx(0.75) and row["sr_paper"] == pytest.approx(0.75)
        assert row["apl_distbug"] == pytest.approx(14.0)
        assert row["apl_paper"] == pytest.approx(28.0 / 3)
        assert row["paired_robots"] == 2
        assert (row["apl_common_distbug"], row["apl_common_paper"]) == (11.0, 10.5)
        assert row["apl_reduction"] == pytest.approx(0.5 / 11)
        assert row["apl_reduction_lo"] <= row["apl_reduction"] <= row["apl_reduction_hi"]
        assert r"\label{table:leave_rule}" in tex and "Task II, turn left" in tex

    def test_other_maps_refused(self, tmp_path):
        ours = write_rollouts(tmp_path / "ours.jsonl", "II", "left", OURS)
        paper = write_rollouts(tmp_path / "paper.jsonl", "II", "left", {**PAPER, 7: OURS[0]})
        with pytest.raises(ValueError, match=r"task II, policy left.*same maps.*\[7\]"):
            leave_rule_table([ours], [paper], n_boot=10)

    def test_policy_without_ours_refused(self, tmp_path):
        ours = write_rollouts(tmp_path / "ours.jsonl", "II", "left", OURS)
        paper = write_rollouts(tmp_path / "paper.jsonl", "II", "right", PAPER)
        with pytest.raises(ValueError, match="no rollouts of right in task II"):
            leave_rule_table([ours], [paper], n_boot=10)


def test_task_one_scores_the_observed_robot(tmp_path):
    """Task I: only the observed robot moves. Robot 0: 10, 20 (ours) and 9, failed (the
    paper's): SR 1 and 1/2, one robot both bring home, reduction 1/10."""
    ours = write_rollouts(tmp_path / "ours.jsonl", "I", "right", OURS)
    paper = write_rollouts(tmp_path / "paper.jsonl", "I", "right", PAPER)
    frame, _ = leave_rule_table([ours], [paper], n_boot=50)
    (row,) = frame.to_dict("records")
    assert (row["robots"], row["sr_distbug"], row["sr_paper"]) == (2, 1.0, 0.5)
    assert row["apl_distbug"] == pytest.approx(15.0) and row["apl_paper"] == pytest.approx(9.0)
    assert row["paired_robots"] == 1 and row["apl_reduction"] == pytest.approx(0.1)


def test_verdict(tmp_path):
    ours = write_rollouts(tmp_path / "ours.jsonl", "II", "right", OURS)
    paper = write_rollouts(tmp_path / "paper.jsonl", "II", "right", PAPER)
    frame, _ = leave_rule_table([ours], [paper], n_boot=50)
    text = leave_verdict(frame)
    assert VERDICTS["leave_rule"] is leave_verdict
    assert "Task II turn right: SR 0.750 [" in text
    assert "on the 2 robots both bring home, APL 11.00 m against 10.50 m" in text
    assert "a reduction of +0.045 [" in text


def test_policies_must_be_rolled_out():
    with pytest.raises(ConfigError, match=r"fusion\.leave_rule\.policies"):
        compose_cfg(["fusion.leave_rule.policies=[nosuch]"])
    with pytest.raises(ConfigError, match=r"fusion\.leave_rule\.policies"):
        compose_cfg(["fusion.leave_rule.policies=[]"])


def test_fusion_rolls_out_under_the_paper_rule(tiny_dry_run):
    """`fusion` rolls out each compared policy on both tasks with planner.leave_rule=paper
    and builds the table once; `all` does neither."""
    cfg = compose_cfg(["profile=tiny"])
    out = tiny_dry_run("fusion")
    jobs = job_counts(out)
    n = len(cfg.fusion.leave_rule.policies) * 2 * int(cfg.eval.shards)
    assert jobs["leave_rollout"] == n and jobs["leave_rule"] == 1, jobs
    every = tiny_dry_run("all")
    assert "leave_rollout" not in job_counts(every) and "eval_leave_paper" not in every.stdout
