"""Table II: paired APL statistics and offline accuracy on hand-built episodes."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from giwt.report.paper import compile_paper, latexmk_available, write_paper
from giwt.report.rollouts import (
    offline_inputs,
    paired_apl_metrics,
    write_rollout_tables,
)
from giwt.sim.evaluate import policy_metrics

#: Turn-left's robot path lengths [m] per scene: robots per scene differ (ragged rows).
LEFT = {0: [10.0, 20.0], 1: [30.0, 40.0, 50.0], 2: [12.0]}
#: A*'s: shorter than turn-left by a different share on every robot.
ASTAR = {0: [8.0, 13.0], 1: [29.0, 30.0, 41.0], 2: [11.5]}


def _episode(task, policy, scene, lengths, reached=None, decisions=((1, 1),)):
    """One episode row as :func:`giwt.sim.evaluate.read_episodes` gives it."""
    reached = [True] * len(lengths) if reached is None else list(reached)
    return {
        "task": task,
        "policy": policy,
        "scene": scene,
        "map_type": "A",
        "seed": scene,
        "observed": 0,
        "reached": reached[0],
        "unreachable": False,
        "path_length": lengths[0],
        "time": 1.0,
        "collisions": 0,
        "sim_time": 1.0,
        "decisions": [{"choice": c, "expert": e} for c, e in decisions],
        "moving_reached": reached,
        "moving_lengths": list(lengths),
    }


def _policy(task, policy, lengths_by_scene, failed=()):
    """Episodes of one policy; ``failed`` holds (scene, robot) pairs that did not arrive."""
    return [
        _episode(task, policy, s, lengths, [(s, k) not in failed for k in range(len(lengths))])
        for s, lengths in lengths_by_scene.items()
    ]


def _scaled(by_scene, factor):
    return {s: [factor * v for v in lengths] for s, lengths in by_scene.items()}


def _halfway(a, b):
    return {s: [(x + y) / 2 for x, y in zip(a[s], b[s], strict=True)] for s in a}


@pytest.fixture
def episodes():
    """Task II: left, CNN 10 % shorter, GraphSAGE halfway to A*, A*; scenes shuffled."""
    rows = (
        _policy("II", "cnn", _scaled(LEFT, 0.9))
        + _policy("II", "left", LEFT)
        + _policy("II", "sage", _halfway(LEFT, ASTAR))
        + _policy("II", "astar", ASTAR)
    )
    return pd.DataFrame(rows).sample(frac=1.0, random_state=0).reset_index(drop=True)


def _row(frame, policy, task="II"):
    return frame[(frame.task == task) & (frame.policy == policy)].iloc[0]


class TestPairedApl:
    """APL reduction and gap closed, paired by map, with the bootstrap over maps."""

    def test_ten_percent_shorter(self, episodes):
        """10 % shorter on every map: 0.1, and every resample of maps gives 0.1 again."""
        r = _row(paired_apl_metrics(episodes, n_boot=200, seed=0), "cnn")
        assert r.apl_red == pytest.approx(0.1)
        assert r.apl_red_lo == pytest.approx(0.1) and r.apl_red_hi == pytest.approx(0.1)
        assert r.paired_robots == 6
        total_left, total_astar = sum(map(sum, LEFT.values())), sum(map(sum, ASTAR.values()))
        assert r.gap_closed == pytest.approx(0.1 * total_left / (total_left - total_astar))

    def test_halfway_closes_half_the_gap(self, episodes):
        """Halfway to A* on every robot: gap closed 0.5 in every draw; A* closes 1.

        Turn-left has no row: it is the reference.
        """
        m = paired_apl_metrics(episodes, n_boot=200, seed=0)
        r = _row(m, "sage")
        assert r.gap_closed == pytest.approx(0.5)
        assert r.gap_closed_lo == pytest.approx(0.5) and r.gap_closed_hi == pytest.approx(0.5)
        assert _row(m, "astar").gap_closed == pytest.approx(1.0)
        assert set(m.policy) == {"cnn", "sage", "astar"}
        assert 0 < r.apl_red_lo < r.apl_red < r.apl_red_hi  # not proportional: a real spread

    def test_pairing_drops_a_robot_one_policy_failed(self):
        """A robot that turn-left failed leaves both APLs: CNN is still 10 % shorter.

        Turn-left's robot 1 of scene 1 fails after 400 m; CNN's arrives after 3 m.
        """
        df = pd.DataFrame(
            _policy("II", "left", {**LEFT, 1: [30.0, 400.0, 50.0]}, failed={(1, 1)})
            + _policy("II", "cnn", {**_scaled(LEFT, 0.9), 1: [27.0, 3.0, 45.0]})
        )
        r = _row(paired_apl_metrics(df, n_boot=100, seed=0), "cnn")
        assert r.apl_red == pytest.approx(0.1) and r.paired_robots == 5
        assert np.isnan(r.gap_closed)  # no A* in this task

    def test_no_gap_to_close(self, episodes):
        """A* no shorter than turn-left (as on tiny maps): gap closed is undefined, NaN."""
        df = pd.concat(
            [episodes[episodes.policy != "astar"], pd.DataFrame(_policy("II", "astar", LEFT))]
        )
        m = paired_apl_metrics(df, n_boot=50, seed=0)
        assert m.gap_closed.isna().all() and _row(m, "astar").apl_red == pytest.approx(0.0)

    def test_task_without_left_or_astar(self, episodes):
        """No turn-left in Task I: NaN columns, no error; no A* in Task II: no gap."""
        task1 = pd.DataFrame(_policy("I", "cnn", LEFT) + _policy("I", "astar", ASTAR))
        df = pd.concat([episodes[episodes.policy != "astar"], task1])
        m = paired_apl_metrics(df, n_boot=50, seed=0)
        stats = [
            "apl_red",
            "apl_red_lo",
            "apl_red_hi",
            "gap_closed",
            "gap_closed_lo",
            "gap_closed_hi",
        ]
        assert m[m.task == "I"][stats].isna().all().all()
        assert set(m[m.task == "I"].policy) == {"cnn", "astar"}
        assert m[m.task == "II"].gap_closed.isna().all()
        assert _row(m, "cnn").apl_red == pytest.approx(0.1)

    @pytest.mark.parametrize(
        "change, what",
        [
            ({2: None}, r"scenes \[2\] are not shared"),
            ({0: [9.0, 18.0, 5.0]}, "a scene is repeated or has a different number of robots"),
        ],
    )
    def test_unpaired_maps_refused(self, episodes, change, what):
        """Other maps (or robots on a map) than turn-left's: an error naming task, policy."""
        cnn = {s: v for s, v in {**_scaled(LEFT, 0.9), **change}.items() if v is not None}
        df = pd.concat(
            [episodes[episodes.policy != "cnn"], pd.DataFrame(_policy("II", "cnn", cnn))]
        )
        with pytest.raises(ValueError, match=f"task II, policy cnn: {what}"):
            paired_apl_metrics(df, n_boot=10, seed=0)


class TestOwnView:
    """Each graph model is paired with the CNN on the same labels (fusion vs own view)."""

    def test_graph_model_against_cnn(self, episodes):
        """GraphSAGE against CNN: the hand-computed reduction over every robot.

        GraphSAGE goes halfway from turn-left to A*, CNN 10 % under turn-left; CNN and
        the oracle have no pair.
        """
        m = paired_apl_metrics(episodes, n_boot=200, seed=0)
        sage = _row(m, "sage")
        total_cnn = 0.9 * sum(map(sum, LEFT.values()))
        total_sage = sum(map(sum, _halfway(LEFT, ASTAR).values()))
        assert sage.own_view == "cnn"
        assert sage.apl_red_vs_own == pytest.approx((total_cnn - total_sage) / total_cnn)
        assert sage.apl_red_vs_own_lo < sage.apl_red_vs_own < sage.apl_red_vs_own_hi
        for p in ("cnn", "astar"):
            assert _row(m, p).own_view == "" and np.isnan(_row(m, p).apl_red_vs_own)

    def test_same_labels_and_missing_cnn(self, episodes):
        """A planner-key-point GIWT pairs with the planner-key-point CNN.

        Not with the snapshot one; a DAgger GIWT without a DAgger CNN gets NaN.
        """
        planner = pd.DataFrame(
            _policy("II", "cnn_planner", _scaled(LEFT, 0.8))
            + _policy("II", "giwt_planner", _scaled(LEFT, 0.72))
            + _policy("II", "giwt_dagger", _scaled(LEFT, 0.7))
        )
        m = paired_apl_metrics(
            pd.concat([episodes, planner], ignore_index=True), n_boot=100, seed=0
        )
        r = _row(m, "giwt_planner")
        assert r.own_view == "cnn_planner" and r.apl_red_vs_own == pytest.approx(0.1)
        assert (r.apl_red_vs_own_lo, r.apl_red_vs_own_hi) == (pytest.approx(0.1),) * 2
        assert _row(m, "giwt_dagger").own_view == ""
        assert np.isnan(_row(m, "giwt_dagger").apl_red_vs_own)

    def test_unpaired_with_cnn_refused(self, episodes):
        """Without turn-left, other maps than the CNN's are still refused, naming both."""
        df = pd.concat(
            [
                episodes[~episodes.policy.isin(["left", "sage"])],
                pd.DataFrame(_policy("II", "sage", {**LEFT, 5: [1.0]})),
            ]
        )
        with pytest.raises(ValueError, match=r"policy sage: scenes \[5\] are not shared with cnn"):
            paired_apl_metrics(df, n_boot=10, seed=0)


class TestPolicyIntervals:
    """Each row's bootstrap interval is its own: no other row moves it."""

    def test_row_does_not_depend_on_other_rows(self, episodes):
        """A task's rows are the same after a larger task and with its policies reordered
        (FT still compares the policies of the same map, so they all stay in).
        """
        bigger = pd.DataFrame(
            [
                _episode("I", "left", s, [10.0 + s], decisions=((1, s % 2 * 2 - 1),))
                for s in range(40)
            ]
        )
        later = episodes.sort_values("policy", ascending=False)
        full = policy_metrics(pd.concat([bigger, later], ignore_index=True), n_boot=200)
        alone = policy_metrics(episodes, n_boot=200)
        key = ["task", "policy"]
        rows = full[full.task == "II"].sort_values(key).reset_index(drop=True)
        pd.testing.assert_frame_equal(rows, alone.sort_values(key).reset_index(drop=True))

    def test_same_maps_same_draws(self, episodes):
        """Policies on the same maps resample the same maps, whatever the rows' order:
        two policies with equal episodes get equal intervals.
        """
        twin = episodes[episodes.policy == "cnn"].assign(policy="cnn_twin")
        both = pd.concat([episodes, twin.sample(frac=1.0, random_state=1)], ignore_index=True)
        m = policy_metrics(both, n_boot=200).set_index("policy")
        cols = [c for c in m.columns if c.endswith(("_lo", "_hi"))]
        assert (m.loc["cnn", cols] == m.loc["cnn_twin", cols]).all()
        assert m.loc["cnn", "apl_lo"] < m.loc["cnn", "apl_hi"]

    def test_intervals_are_those_of_resampled_episodes(self):
        """Each interval is that of the metric recomputed on resampled episodes.

        The reference draws episodes (in scene order) from the row's generator, one
        draw at a time, and takes percentiles.
        """
        rows = [
            _episode(
                "I",
                "cnn",
                s,
                [10.0 + s % 7],
                reached=[s % 5 != 0],
                decisions=[(1, 1)] * (s % 3) + [(-1, 1), (1, 0)],
            )
            for s in range(30)
        ]
        df = pd.DataFrame(rows).sample(frac=1.0, random_state=2)
        got = policy_metrics(df, n_boot=150, seed=3).iloc[0]
        ep = df.sort_values("scene").reset_index(drop=True)
        rng = np.random.default_rng(3)
        draws = {"acc": [], "apl": [], "sr": []}
        for _ in range(150):
            g = ep.iloc[rng.integers(0, len(ep), len(ep))]
            scored = [
                d["choice"] == d["expert"] for ds in g.decisions for d in ds if d["expert"] != 0
            ]
            draws["acc"].append(np.mean(scored))
            draws["apl"].append(g[g.reached].path_length.mean())
            draws["sr"].append(g.reached.mean())
        for key, vals in draws.items():
            lo, hi = np.percentile(vals, [2.5, 97.5])
            assert (got[f"{key}_lo"], got[f"{key}_hi"]) == (pytest.approx(lo), pytest.approx(hi))
        assert got.acc_lo < got.acc < got.acc_hi and got.sr_lo < got.sr < got.sr_hi
        # the point values are the metrics on the episodes as observed
        scored = [d["choice"] == d["expert"] for ds in ep.decisions for d in ds if d["expert"] != 0]
        assert got.acc == pytest.approx(np.mean(scored))
        assert got.apl == pytest.approx(ep[ep.reached].path_length.mean())
        assert got.sr == pytest.approx(ep.reached.mean())
        assert got.decisions == sum(len(ds) for ds in ep.decisions) and got.episodes == 30


@pytest.fixture
def written(tmp_path, episodes):
    """Both tasks' episodes as rollout files, and ``write(offline)`` -> (metrics, outputs)."""
    both = pd.concat([episodes, episodes.assign(task="I")], ignore_index=True)
    files = []
    for (task, policy), g in both.groupby(["task", "policy"]):
        f = tmp_path / "runs" / f"{task}_{policy}.jsonl"
        f.parent.mkdir(exist_ok=True)
        f.write_text("".join(json.dumps(e) + "\n" for e in g.to_dict("records")))
        files.append(f)
    cfg = OmegaConf.create(
        {
            "report": {"bootstrap": 100, "table3_maps": 2, "table3_policies": ["left", "cnn"]},
            "seed": 0,
            "profile": "tiny",
        }
    )
    out = SimpleNamespace(
        **{
            k: tmp_path / "tables" / f"{k}.out"
            for k in ("table2", "table2_csv", "table3", "table3_csv", "episodes")
        }
    )

    def write(offline):
        return write_rollout_tables(cfg, files, out, offline)["metrics"], out

    return SimpleNamespace(write=write, episodes=both)


def _metrics_json(path, model, **extra):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"model": model, "dataset": "task2", "seed": 0, **extra}))
    return path


class TestOfflineAccuracy:
    """The offline test accuracy of each rolled-out checkpoint beside the agreement."""

    def test_column_csv_and_tex(self, tmp_path, written):
        """offline_acc is read from metrics.json; the CSV and tex gain the new columns.

        Rules and the oracle get NaN; the CSV keeps every policy_metrics column first.
        """
        offline = {
            (t, p): _metrics_json(tmp_path / t / p / "metrics.json", p, test_acc=acc)
            for t in ("I", "II")
            for p, acc in (("cnn", 0.812), ("sage", 0.7))
        }
        metrics, out = written.write(offline)
        assert _row(metrics, "cnn", "I").offline_acc == pytest.approx(0.812)
        assert _row(metrics, "sage", "II").offline_acc == pytest.approx(0.7)
        assert metrics[metrics.policy.isin(["left", "astar"])].offline_acc.isna().all()
        header = out.table2_csv.read_text().splitlines()[0].split(",")
        old = list(policy_metrics(written.episodes, n_boot=1).columns)
        assert header[: len(old)] == old
        assert {
            "offline_acc",
            "paired_robots",
            "apl_red",
            "apl_red_lo",
            "apl_red_hi",
            "gap_closed",
            "gap_closed_lo",
            "gap_closed_hi",
        } <= set(header)
        tex = out.table2.read_text()
        for head in (
            "& Acc &",
            "& offline Acc &",
            "& APL [m] &",
            "& APL red. [\\%] &",
            "& gap closed &",
            "& SR",
        ):
            assert head in tex
        assert "\\textbf{0.812}" in tex and "& 0.700 &" in tex  # offline: the highest bold
        # APL red. in percent: CNN's 10 % is bold, A*'s 18.2 % is not ranked
        assert "\\textbf{10.0 {\\scriptsize [10.0, 10.0]}}" in tex
        assert "18.2 {\\scriptsize" in tex and "\\textbf{18.2" not in tex
        gap_cnn = 0.1 * 162.0 / (162.0 - 132.5)  # the sums of LEFT and ASTAR
        assert f"\\textbf{{{gap_cnn:.2f} {{\\scriptsize [" in tex
        assert "& 0.50 {\\scriptsize [0.50, 0.50]} &" in tex  # GraphSAGE: halfway
        assert "maps with replacement" in tex and "95\\% percentile bootstrap" in tex

    def test_without_offline(self, written):
        """No checkpoints given: the column is there and empty; the cells show "--"."""
        metrics, _ = written.write(None)
        assert metrics.offline_acc.isna().all()

    def test_missing_test_acc(self, tmp_path, written):
        """A metrics.json without test_acc is refused, naming the file."""
        bad = _metrics_json(tmp_path / "bad" / "metrics.json", "cnn", val_acc=0.5)
        with pytest.raises(ValueError, match=f"{bad}: metrics.json has no test_acc"):
            written.write({("I", "cnn"): bad})

    def test_wrong_model_or_policy(self, tmp_path, written):
        """Metrics of another model, or for a policy that did not roll out, are refused."""
        gat = _metrics_json(tmp_path / "gat" / "metrics.json", "gat", test_acc=0.5)
        with pytest.raises(ValueError, match="model 'gat', given for policy 'cnn'"):
            written.write({("I", "cnn"): gat})
        with pytest.raises(ValueError, match=r"\('I', 'gat'\).*no rollout episodes"):
            written.write({("I", "gat"): gat})

    def test_planner_and_dagger_policies_read_their_base_model(self, tmp_path):
        """A planner-key-point or DAgger policy's checkpoint holds its base model."""
        from giwt.report.rollouts import offline_accuracy

        path = _metrics_json(tmp_path / "p" / "metrics.json", "giwt_best", test_acc=0.75)
        frame = offline_accuracy(
            {("I", "giwt_best_planner"): path, ("II", "giwt_best_dagger"): path}
        )
        assert list(frame.offline_acc) == [0.75, 0.75]
        with pytest.raises(ValueError, match="given for policy 'cnn_planner' \\(model 'cnn'\\)"):
            offline_accuracy({("I", "cnn_planner"): path})

    def test_offline_inputs(self):
        """The workflow's ``task:policy`` keys become the (task, policy) mapping."""
        assert offline_inputs(["I:cnn", "II:giwt"], ["a.json", "b.json"]) == {
            ("I", "cnn"): "a.json",
            ("II", "giwt"): "b.json",
        }
        with pytest.raises(ValueError, match="one 'task:policy' key per path"):
            offline_inputs(["I:cnn"], ["a.json", "b.json"])


@pytest.mark.skipif(not latexmk_available(), reason="latexmk is not installed")
def test_table2_compiles(tmp_path, written):
    """The wide Table II compiles in the results paper (scaled to the line width)."""
    offline = {("II", "cnn"): _metrics_json(tmp_path / "m" / "metrics.json", "cnn", test_acc=0.8)}
    _, out = written.write(offline)
    table = out.table2.with_suffix(".tex")
    table.write_text(out.table2.read_text())
    pdf = compile_paper(
        write_paper(tmp_path / "paper" / "main.tex", [table], [], "t", "tiny", {}), require=True
    )
    assert pdf.read_bytes().startswith(b"%PDF")
