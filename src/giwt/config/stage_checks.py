"""Config checks of the stages: model, training, planner, simulation, evaluation, FOV
sweep, report, logger and profile (the fusion study's: giwt.config.fusion_checks) (registered with
:func:`giwt.config.checks.section_check`).
"""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from giwt.config.base import (
    LEAVE_RULES,
    TASKS,
    TRAIN_BATCHING,
    TRAIN_DEVICES,
    TRAIN_PRECISIONS,
    available_profiles,
    eval_maps,
)
from giwt.config.checks import require, section_check


def check_device_name(name: str) -> None:
    """Refuse a ``trainer.device`` that is not one of :data:`TRAIN_DEVICES`."""
    require(name in TRAIN_DEVICES, "trainer.device", name, f"must be one of {TRAIN_DEVICES}")


def check_precision_name(name: str) -> None:
    """Refuse a ``trainer.precision`` that is not one of :data:`TRAIN_PRECISIONS`."""
    require(
        name in TRAIN_PRECISIONS, "trainer.precision", name, f"must be one of {TRAIN_PRECISIONS}"
    )


#: The trainer's on/off switches of speed (layout and kernels), each true or false.
TRAINER_SWITCHES = ("channels_last", "lookup_stem")


def check_trainer_switches(trainer: DictConfig) -> None:
    """Refuse a :data:`TRAINER_SWITCHES` value of ``trainer`` that is not a boolean."""
    for key in TRAINER_SWITCHES:
        value = trainer[key]
        require(isinstance(value, bool), f"trainer.{key}", value, "must be true or false")


@section_check("model")
def _check_model(cfg: DictConfig) -> None:
    from giwt.model_options import validate_model_cfg  # self_term, beta, pos_embedding

    validate_model_cfg(cfg.model)
    m = cfg.model
    for key in ("in_channels", "feature_dim", "mapper_hidden"):
        require(
            isinstance(m[key], int) and not isinstance(m[key], bool) and m[key] >= 1,
            f"model.{key}",
            m[key],
            "must be an integer >= 1",
        )
    widths = list(m.encoder_channels)
    require(
        len(widths) == 3 and all(isinstance(w, int) and w >= 1 for w in widths),
        "model.encoder_channels",
        widths,
        "must be three integer widths >= 1",
    )


@section_check("trainer")
def _check_trainer(cfg: DictConfig) -> None:
    t = cfg.trainer
    require(t.max_epochs >= 1, "trainer.max_epochs", t.max_epochs, "must be >= 1")
    require(t.patience >= 1, "trainer.patience", t.patience, "must be >= 1")
    require(t.lr > 0, "trainer.lr", t.lr, "must be > 0")
    require(t.weight_decay >= 0, "trainer.weight_decay", t.weight_decay, "must be >= 0")
    check_device_name(t.device)
    require(t.threads >= 1, "trainer.threads", t.threads, "must be >= 1")
    require(
        t.batching in TRAIN_BATCHING,
        "trainer.batching",
        t.batching,
        f"must be one of {TRAIN_BATCHING}",
    )
    check_precision_name(t.precision)
    check_trainer_switches(t)
    require(
        t.cuda_batch_size is None
        or (isinstance(t.cuda_batch_size, int) and t.cuda_batch_size >= 1),
        "trainer.cuda_batch_size",
        t.cuda_batch_size,
        "must be null or an integer >= 1",
    )
    seeds = list(t.seeds)
    require(
        len(seeds) >= 1
        and all(int(v) == v and v >= 0 for v in seeds)
        and len(set(seeds)) == len(seeds),
        "trainer.seeds",
        seeds,
        "must be a non-empty list of distinct integers >= 0",
    )
    if "logger" in cfg:
        require(
            t.experiment in cfg.logger.experiments,
            "trainer.experiment",
            t.experiment,
            f"must be a key of logger.experiments: {list(cfg.logger.experiments)}",
        )


@section_check("planner")
def _check_planner(cfg: DictConfig) -> None:
    pl = cfg.planner
    ranges = [
        ("rate", pl.rate > 0, "> 0"),
        ("k", pl.k > 0, "> 0"),
        ("theta_0", 0 < pl.theta_0 < 90, "in (0, 90) [deg]"),
        ("theta_1", 0 <= pl.theta_1 < 90, "in [0, 90) [deg]"),
        ("r_goal", pl.r_goal > 0, "> 0"),
        (
            "v_safe_min",
            0 < pl.v_safe_min <= cfg.robot.v_max,
            f"in (0, robot.v_max={cfg.robot.v_max}]",
        ),
        ("follow_dist", pl.follow_dist > 0, "> 0"),
        ("follow_lookahead", pl.follow_lookahead > 0, "> 0"),
        ("w_turn", pl.w_turn > 0, "> 0"),
        ("leave_margin", pl.leave_margin > 0, "> 0"),
        ("loop_radius", pl.loop_radius > 0, "> 0"),
        ("loop_min_length", pl.loop_min_length >= 0, ">= 0"),
        ("loop_anchor_step", pl.loop_anchor_step > 0, "> 0"),
        ("loop_winding", 180 < pl.loop_winding <= 360, "in (180, 360] [deg]"),
        ("follow_lost_dist", pl.follow_lost_dist > 0, "> 0"),
        ("safety_dist", pl.safety_dist > 0, "> 0"),
        ("goal_fix_tol", pl.goal_fix_tol > 0, "> 0"),
    ]
    ranges.append(("leave_rule", pl.leave_rule in LEAVE_RULES, f"one of {LEAVE_RULES}"))
    if "disc_horizon" in pl:  # its own key, split from follow_lost_dist
        ranges.append(("disc_horizon", pl.disc_horizon > 0, "> 0"))
    for name, ok, why in ranges:
        require(ok, f"planner.{name}", pl[name], f"must be {why}")
    require(
        pl.astar_fallback in (-1, 1),
        "planner.astar_fallback",
        pl.astar_fallback,
        "must be 1 (left) or -1 (right)",
    )


@section_check("sim")
def _check_sim(cfg: DictConfig) -> None:
    s = cfg.sim
    require(s.max_time > 0, "sim.max_time", s.max_time, "must be > 0")
    require(s.dt > 0, "sim.dt", s.dt, "must be > 0")
    if "planner" in cfg:
        ratio = 1.0 / (float(cfg.planner.rate) * float(s.dt))
        ok = round(ratio) >= 1 and abs(ratio - round(ratio)) <= 1e-6
        require(
            ok,
            "sim.dt",
            s.dt,
            f"must divide the planner period 1/planner.rate={1.0 / cfg.planner.rate} s",
        )


@section_check("eval")
def _check_eval(cfg: DictConfig) -> None:
    from giwt.registry import policy, policy_names

    e = cfg.eval
    counts = e.maps_per_task
    if OmegaConf.is_dict(counts):
        require(
            set(counts) == set(TASKS),
            "eval.maps_per_task",
            OmegaConf.to_container(counts),
            f"a per-task mapping must name exactly the tasks {list(TASKS)}",
        )
        fields = {f"eval.maps_per_task.{task}": counts[task] for task in TASKS}
    else:
        fields = {"eval.maps_per_task": counts}
    fields["eval.shards"] = e.shards
    for field, n in fields.items():
        require(
            isinstance(n, int) and not isinstance(n, bool) and n >= 1,
            field,
            n,
            "must be an integer >= 1",
        )
    require(e.trajectories >= 0, "eval.trajectories", e.trajectories, "must be >= 0")
    fewest = min(eval_maps(cfg, task) for task in TASKS)
    require(
        e.shards <= fewest,
        "eval.shards",
        e.shards,
        f"must be <= the fewest evaluation maps of a task ({fewest}, eval.maps_per_task)",
    )
    known = policy_names()
    for name in e.policies:
        require(
            name in known,
            "eval.policies",
            list(e.policies),
            f"unknown policy {name!r}; known: {list(known)}",
        )
        if name in known and policy(name).source == "dagger":
            require(
                cfg.data.dagger_rounds >= 1,
                "eval.policies",
                list(e.policies),
                f"{name!r} rolls out the last DAgger round, but data.dagger_rounds="
                f"{cfg.data.dagger_rounds}",
            )


@section_check("fov")
def _check_fov(cfg: DictConfig) -> None:
    from giwt.registry import model_names

    f = cfg.fov
    radii = list(f.radii)
    require(
        len(radii) >= 1 and all(r > 0 for r in radii),
        "fov.radii",
        radii,
        "must be a non-empty list of radii > 0 [m]",
    )
    for name in f.datasets:
        require(
            name in cfg.data.catalog,
            "fov.datasets",
            list(f.datasets),
            f"unknown dataset {name!r}; known: {list(cfg.data.catalog)}",
        )
    for name in f.models:
        require(
            name in model_names(),
            "fov.models",
            list(f.models),
            f"unknown model {name!r}; known: {model_names()}",
        )
    require(f.max_epochs >= 1, "fov.max_epochs", f.max_epochs, "must be >= 1")


@section_check("report")
def _check_report(cfg: DictConfig) -> None:
    from giwt.registry import model_names, policy_names

    r = cfg.report
    for name in r.models:
        require(
            name in model_names(),
            "report.models",
            list(r.models),
            f"unknown model {name!r}; known: {model_names()}",
        )
    for name in r.trajectory_policies:
        require(
            name in cfg.eval.policies,
            "report.trajectory_policies",
            list(r.trajectory_policies),
            f"{name!r} is not in eval.policies",
        )
    require(
        r.tsne_checkpoint_data in cfg.data.catalog,
        "report.tsne_checkpoint_data",
        r.tsne_checkpoint_data,
        f"must be one of {list(cfg.data.catalog)}",
    )
    for key in ("bootstrap", "table3_maps"):
        require(r[key] >= 1, f"report.{key}", r[key], "must be >= 1")
    for name in r.table3_policies:
        require(
            name in policy_names(),
            "report.table3_policies",
            list(r.table3_policies),
            f"unknown policy {name!r}; known: {list(policy_names())}",
        )
    require(r.tsne_samples >= 2, "report.tsne_samples", r.tsne_samples, "must be >= 2")
    for model, row in r.paper_table1.items():
        require(
            model in model_names(),
            "report.paper_table1",
            model,
            f"unknown model {model!r}; known: {model_names()}",
        )
        for dataset, acc in row.items():
            require(
                dataset in cfg.data.catalog and 0 <= acc <= 1,
                f"report.paper_table1.{model}.{dataset}",
                acc,
                f"must be an accuracy in [0, 1] of a dataset in {list(cfg.data.catalog)}",
            )
    require(r.tsne_perplexity > 0, "report.tsne_perplexity", r.tsne_perplexity, "must be > 0")
    require(
        len(r.formats) >= 1 and "pdf" in r.formats,
        "report.formats",
        list(r.formats),
        "must include pdf (the paper includes the PDFs)",
    )
    a = r.ablation
    require(
        a.data in cfg.data.catalog,
        "report.ablation.data",
        a.data,
        f"must be one of {list(cfg.data.catalog)}",
    )
    require(
        len(a.seeds) >= 1 and all(isinstance(s, int) for s in a.seeds),
        "report.ablation.seeds",
        list(a.seeds),
        "must be a non-empty list of integer seeds",
    )
    from giwt.report.ablation import ablation_grid

    ablation_grid(cfg)  # names a bad axis or value


@section_check("logger")
def _check_logger(cfg: DictConfig) -> None:
    for key in ("enabled", "defer"):
        require(
            isinstance(cfg.logger[key], bool),
            f"logger.{key}",
            cfg.logger[key],
            "must be true or false",
        )


@section_check("profile")
def _check_profile(cfg: DictConfig) -> None:
    require(
        cfg.profile in available_profiles(),
        "profile",
        cfg.profile,
        f"must be one of {available_profiles()} (conf/profile/)",
    )
